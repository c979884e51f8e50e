"""skyemu: drones, ground vehicles and a wireless network emulator (facade)."""
