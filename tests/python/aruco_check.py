"""Independent check of the sim's rendering: OpenCV's ArUco detector (dictionary
DICT_APRILTAG_36h11), which shares no code with the AprilTag library, must find the target tag in
the frames the sim wrote, at the corners the camera model projects from ground truth.

    .venv/bin/python tests/python/aruco_check.py FRAMES_DIR TAG_ID

Prints one summary line; exits 1 if the tag is missed in more than 5 % of the frames where it
is fully in view, or the median corner error exceeds 1.5 px.
"""

import glob
import json
import os
import sys

import cv2
import numpy as np


def main(frames_dir, tag_id):
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    parameters = cv2.aruco.DetectorParameters()
    parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(dictionary, parameters)
    in_view, found, errors = 0, 0, []
    for meta_path in sorted(glob.glob(os.path.join(frames_dir, "frame-*.json"))):
        meta = json.load(open(meta_path))
        image = cv2.imread(meta_path[:-5] + ".pgm", cv2.IMREAD_GRAYSCALE)
        if image is None:
            continue
        h, w = image.shape
        corners = meta["tag_corners_px"]
        if any(c is None for c in corners):
            continue
        truth = np.array(corners)
        margin = 5
        if not (truth[:, 0].min() > margin and truth[:, 1].min() > margin and truth[:, 0].max() < w - margin and truth[:, 1].max() < h - margin):
            continue
        # Big enough to decode: at least ~3 px per cell of the 10-cell tag.
        if np.linalg.norm(truth[0] - truth[1]) < 24:
            continue
        in_view += 1
        marker_corners, ids, _ = detector.detectMarkers(image)
        if ids is None or tag_id not in ids.flatten():
            continue
        found += 1
        detected = marker_corners[list(ids.flatten()).index(tag_id)].reshape(4, 2)
        # OpenCV puts pixel centres at integer coordinates; the sim at +0.5.
        detected = detected + 0.5
        for t in truth:
            errors.append(np.min(np.linalg.norm(detected - t, axis=1)))
    if in_view == 0:
        print(f"aruco: no frame in {frames_dir} has the tag fully in view")
        return 1
    median = float(np.median(errors)) if errors else float("inf")
    rate = found / in_view
    print(f"aruco: found tag {tag_id} in {found}/{in_view} frames ({rate:.0%}); corner error median {median:.2f} px")
    return 0 if rate >= 0.95 and median < 1.5 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], int(sys.argv[2])))
