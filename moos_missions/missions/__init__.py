"""Aquaticus missions in the project's terms: the field frame (``field``) and the game variables'
text formats (``gamevars``), shared by pSplashAgent, the simulated game and the field tools."""
