"""firmware: the robot runtime — hardware interfaces and the sense → perceive → decide → act → signal loop."""
