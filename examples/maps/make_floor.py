"""Writes floor.pgm / floor.yaml: a synthetic office floor in ROS map_server format (as map_saver
writes it: occupied 0, free 254, unknown 205). Run from the repository root:

    .venv/bin/python examples/maps/make_floor.py
"""

from pathlib import Path

import numpy as np
from PIL import Image

RES = 0.05  # [m/pixel]
W, H = 24.0, 14.0  # [m]


def px(metres: float) -> int:
    return round(metres / RES)


def main() -> None:
    img = np.full((px(H), px(W)), 254, dtype=np.uint8)  # rows: top of the map first
    wall = px(0.15)

    def block(x0, y0, x1, y1, value=0):  # metres, y up
        img[px(H - y1) : px(H - y0), px(x0) : px(x1)] = value

    block(0, 0, W, 0.15), block(0, H - 0.15, W, H), block(0, 0, 0.15, H), block(W - 0.15, 0, W, H)
    # a corridor 2.6 m wide along x between two rows of rooms, doors 1.2 m wide
    for y in (5.4, 8.0):
        block(0, y, W, y + 0.15)
    for i, x in enumerate(np.arange(4.0, W, 4.0)):
        block(x, 0, x + 0.15, 5.4)
        block(x, 8.15, x + 0.15, H)
        door = x - 2.6 + (0.4 if i % 2 else 0.0)
        block(door, 5.4, door + 1.2, 5.55, 254)
        block(door + 0.6, 8.0, door + 1.8, 8.15, 254)
    # furniture in some rooms and a pillar in the corridor
    block(1.2, 1.2, 2.8, 2.2), block(9.0, 10.0, 10.4, 11.2), block(17.5, 1.0, 18.5, 3.0)
    block(12.0, 6.5, 12.4, 6.9)
    img[: wall // 2, : wall // 2] = 205  # an unknown corner, as a real scan would have
    out = Path(__file__).parent
    Image.fromarray(img, mode="L").save(out / "floor.pgm")
    (out / "floor.yaml").write_text(
        "image: floor.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )


if __name__ == "__main__":
    main()
