"""The unit cell's solver: its problem, Hertz map, rest state, joint Newton increment, compiled load chain, active-set Newton and rows."""
