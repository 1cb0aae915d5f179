"""Looking at episodes: Rerun recordings (rerun_view.py)."""
