"""InteractionMPC: measurement -> OCP -> solver -> q_d command stream, with safety fallbacks."""
