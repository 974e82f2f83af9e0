"""Colour of a cone box: the seed's k-means + hue bands, and the robust classifier."""
import cv2
import numpy as np
import pytest

from perception.colour import classify_colour, seed_colour, seed_hue_colour


def hsv_patch(h, s, v, size=(40, 30)):
    hsv = np.zeros(size + (3,), np.uint8)
    hsv[:] = (h, s, v)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)


BOX = (0, 0, 30, 40)


@pytest.mark.parametrize("hue,expected", [(0, "red"), (15, "red"), (16, "yellow"), (34, "yellow"),
                                          (35, "green"), (91, "green"), (92, "blue"), (129, "blue"),
                                          (130, "red"), (175, "red")])
def test_seed_hue_bands(hue, expected):
    assert seed_hue_colour(hue) == expected


@pytest.mark.parametrize("h,name", [(2, "red"), (12, "orange"), (28, "yellow"), (60, "green"), (110, "blue"),
                                     (172, "red")])
def test_saturated_patches(h, name):
    bgr = hsv_patch(h, 220, 200)
    assert classify_colour(bgr, BOX) == name
    # the seed cannot tell orange from red and has no orange
    assert seed_colour(bgr, BOX) == ("red" if name == "orange" else name)


def test_hsv_argument_gives_the_same_answer():
    bgr = hsv_patch(110, 220, 200)
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    assert classify_colour(None, BOX, hsv=hsv) == classify_colour(bgr, BOX) == "blue"


@pytest.mark.parametrize("s,v", [(10, 240), (30, 128), (200, 20), (0, 0)])
def test_grey_white_black_are_unknown_not_red(s, v):
    bgr = hsv_patch(0, s, v)
    assert classify_colour(bgr, BOX) == "unknown"
    assert seed_colour(bgr, BOX) == "red"     # the seed's weakness: everything else is red


def test_bright_light_washed_yellow():
    # sunlit yellow: high value, moderate saturation, hue drifting towards green-yellow
    bgr = hsv_patch(36, 70, 245)
    assert classify_colour(bgr, BOX) == "yellow"
    assert seed_colour(bgr, BOX) == "green"       # the seed's failure in bright light


def test_yellow_cone_on_grey_floor_with_black_band():
    # a yellow lower half with a black band and asphalt at the sides: the mean is muddy
    img = hsv_patch(0, 0, 110, size=(40, 30))                 # asphalt
    cone = hsv_patch(27, 230, 230, size=(40, 30))
    img[20:40, 8:22] = cone[20:40, 8:22]
    img[26:30, 8:22] = (10, 10, 10)                            # black band
    assert classify_colour(img, BOX) == "yellow"


def test_mixed_patch_is_unknown():
    img = hsv_patch(110, 220, 200)
    img[:, 15:] = hsv_patch(28, 220, 220)[:, 15:]     # half blue, half yellow
    assert classify_colour(img, BOX) == "unknown"


def test_mostly_grey_box_with_a_few_coloured_pixels_is_unknown():
    img = hsv_patch(0, 0, 120)
    img[30, 10] = hsv_patch(110, 220, 200)[0, 0]
    assert classify_colour(img, BOX) == "unknown"


def test_empty_or_outside_box():
    img = hsv_patch(110, 220, 200)
    assert classify_colour(img, (50, 50, 60, 60)) == "unknown"
    assert seed_colour(img, (50, 50, 60, 60)) == "unknown"
