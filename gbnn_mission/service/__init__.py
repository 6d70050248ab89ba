"""The replanning service: fly a survey and replan it from where the vehicle is when obstacles
appear, move or vanish (the paper's Sec. 3.2 on a live MAVLink link)."""
