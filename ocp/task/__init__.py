"""The task: the head and its penetrations (eq. 12-15), the planned trajectory (eq. 15-16)."""
