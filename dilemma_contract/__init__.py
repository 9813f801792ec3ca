"""The study's contract: what the trainer writes and the service reads, defined once.

The scenario catalog, the vocabulary (object kinds, outcomes, option categories, algorithm names,
colours, display strings in every language), the run-directory layout and its typed files, and
the metrics both sides report. It imports neither ``trainer`` nor ``backend``, and nothing that
simulates or learns (no gymnasium, highway-env or torch), so the service installs without them.
"""
