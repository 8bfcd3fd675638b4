"""Motion planning: the square task, ABB-style MoveL references (and later generators)."""
