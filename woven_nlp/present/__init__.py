"""What a person reads: figures and the yarns' geometry."""
