"""World: MJCF models, procedural/grocery textures, scene builder for store and lab layouts."""
