"""MuJoCo simulator node, demonstration recorder and bag player of C4IL."""
