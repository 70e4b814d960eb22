"""The interaction OCP: prediction model (19), cost (20), constraints (21)-(22), references."""
