"""Missions built from CxBR contexts: each one a declarative file plus the behaviours it names."""
