"""Development tools of the repository (never installed): see tools/process.py."""
