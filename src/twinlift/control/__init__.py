"""Controllers: the paper's geometric controller (``geometric``); the attitude layer
(``attitude``)."""
