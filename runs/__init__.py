"""The measured-run format: the project's one data contract (see README)."""
