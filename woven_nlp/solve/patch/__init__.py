"""A patch's solver (periodic or finite, any weave): its problem, nested path, joint Newton, border rows, order, rest states."""
