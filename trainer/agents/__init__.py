"""DQN agents: the learner, its Q-networks, experience memories, n-step returns and exploration
schedules (the configuration is ``dilemma_contract.training_config``)."""
