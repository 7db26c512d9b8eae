"""Embodiment graphs, structured-graph correspondence and the correspondence reward node of C4IL."""
