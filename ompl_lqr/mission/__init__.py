"""The on-orbit assembly mission: scenario files, legs (plan + fly), flown-trajectory acceptance,
the timeline and the report."""
