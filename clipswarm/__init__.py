"""clipswarm: words to drone light shows (the console command lives in :mod:`clipswarm.cli`)."""
