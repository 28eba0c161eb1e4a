"""Neural WAIL, GAIL and BC on gymnasium (MuJoCo and classic control), TRPO+GAE policies."""
