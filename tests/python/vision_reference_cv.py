"""Writes OpenCV's results for the first two steps of the detection chain on
an 8-bit PNG, for sim-server's tests/vision_opencv.rs to compare against:
GaussianBlur 3x3 sigma S (BORDER_REFLECT_101) and the mean adaptive threshold
WINDOW x WINDOW +-OFFSET on the blurred image, dark and bright.

usage: vision_reference_cv.py IN.png SIGMA WINDOW OFFSET OUT_BLUR.png OUT_MASK.png
"""
import sys

import cv2
import numpy as np

src, sigma, window, offset, out_blur, out_mask = sys.argv[1:7]
img = cv2.imread(src, cv2.IMREAD_GRAYSCALE)
g = cv2.GaussianBlur(img, (3, 3), float(sigma))
dark = cv2.adaptiveThreshold(g, 1, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV, int(window), int(offset))
bright = cv2.adaptiveThreshold(255 - g, 1, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV, int(window), int(offset))
cv2.imwrite(out_blur, g)
cv2.imwrite(out_mask, ((dark | bright) * 255).astype(np.uint8))
