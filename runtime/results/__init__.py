"""What a flight produced: objective (5) metrics, plots."""
