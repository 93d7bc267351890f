"""The five activities of paper Sec. V-A (Table II), in the paper's order, with their labels."""

ACTIVITIES = ("dyn_push", "dyn_tap", "rb_inter", "rb_push_hold", "rb_tap")
ACTIVITY_LABELS = {
    "dyn_push": "Dyn. Push",
    "dyn_tap": "Dyn. Tap",
    "rb_inter": "RB Inter.",
    "rb_push_hold": "RB P&H",
    "rb_tap": "RB Tap",
}
