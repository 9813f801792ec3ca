"""DQN agents: configuration, networks, replay memories, schedules and the learner."""
