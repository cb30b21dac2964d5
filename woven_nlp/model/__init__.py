"""The symbolic energy: one yarn Function mapped over a domain, the unit cell's chain and the patch."""
