"""Controllers: state feedback (eq. 21), the observer-based law, the observer, tuning, the C twin."""
