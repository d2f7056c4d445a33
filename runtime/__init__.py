"""quadpath: coordinated path-following control of quadcopters (Kim, Pyrkin, Borisov)."""
