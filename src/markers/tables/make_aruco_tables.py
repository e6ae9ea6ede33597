"""Writes OpenCV's predefined ArUco dictionaries as the bit tables visphere reads.

Run with any Python that has OpenCV (`opencv-python-headless`):

    python src/markers/tables/make_aruco_tables.py src/markers/tables

One file per dictionary, `aruco_<N>x<N>.txt` (the 1000-marker tables, of which OpenCV's 50-, 100-
and 250-marker dictionaries are the first rows, checked here) and `aruco_original.txt`: a comment
line, then one marker a line, in id order, its N x N cells row-major from the top-left as one
hexadecimal number, the top-left cell the most significant bit, 1 = white.
"""

import sys
from pathlib import Path

import cv2
import numpy as np

SIZES = {4: "4X4", 5: "5X5", 6: "6X6", 7: "7X7"}


def bits_of(dictionary, marker_id):
    row = dictionary.bytesList[marker_id : marker_id + 1]
    return cv2.aruco.Dictionary.getBitsFromByteList(row, dictionary.markerSize)


def code_of(bits):
    value = 0
    for bit in bits.reshape(-1):
        value = (value << 1) | int(bit)
    return value


def write_table(path, dictionary, source):
    n = dictionary.markerSize
    digits = (n * n + 3) // 4
    lines = [f"# {source}, OpenCV {cv2.__version__} (Apache-2.0): {n}x{n} cells, row-major, MSB top-left, 1 = white"]
    for marker_id in range(dictionary.bytesList.shape[0]):
        lines.append(f"{code_of(bits_of(dictionary, marker_id)):0{digits}x}")
    path.write_text("\n".join(lines) + "\n")


def main(out_dir):
    out = Path(out_dir)
    for n, name in SIZES.items():
        full = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, f"DICT_{name}_1000"))
        for count in (50, 100, 250):
            part = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, f"DICT_{name}_{count}"))
            assert part.bytesList.shape[0] == count
            assert np.array_equal(part.bytesList, full.bytesList[:count]), (name, count)
        write_table(out / f"aruco_{n}x{n}.txt", full, f"cv2.aruco.DICT_{name}_1000")
    original = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_ARUCO_ORIGINAL)
    write_table(out / "aruco_original.txt", original, "cv2.aruco.DICT_ARUCO_ORIGINAL")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else ".")
