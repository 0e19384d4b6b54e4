"""Mission-side code shared by the boat apps and the tools: the field frame and the game variables."""
