"""What the rig's vision system sees of the serve (the outcome stand-in's camera)."""
