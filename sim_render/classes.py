"""Object classes of the detector, in the order of the YOLO labels and `data.yaml`."""

CLASS_NAMES: tuple[str, ...] = ("robot", "rat", "grain", "charger", "led_tower")
ROBOT, RAT, GRAIN, CHARGER, LED_TOWER = range(len(CLASS_NAMES))
