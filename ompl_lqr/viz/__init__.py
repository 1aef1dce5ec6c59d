"""Figures in the paper's form (planning, control, mission snapshots) and the offline 3D replay."""
