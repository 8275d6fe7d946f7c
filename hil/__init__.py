"""Hardware in the loop: the real firmware in simavr, the real gateway, a radio model between."""
