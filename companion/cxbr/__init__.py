"""Context-Based Reasoning: a small, general framework (pure, no I/O)."""
