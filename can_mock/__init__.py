"""Barrett WAM pucks and safety board on a SocketCAN bus, for hardware-in-loop tests."""
