"""Colour words a goal may use and the colours an element shows (for DOMnet's goal-match channels and the
Colour and Shade element sets).

"Click on the red circle", "Select all the shades of blue": a colour in a goal names elements by how they look.
Two readings, two channels: a CSS colour name is an exact colour ("olive" is not "yellow"), and a basic colour
term also names every shade of its hue (pale and dark greens are "shades of green").
"""

from __future__ import annotations

import colorsys
from functools import lru_cache

from webagent.core.dom import DOMElement

# The CSS Color Module Level 4 named colours (as 0xRRGGBB), the names a page's own markup and most goals use.
CSS_COLOURS: dict[str, int] = {
    "aliceblue": 0xf0f8ff, "antiquewhite": 0xfaebd7, "aqua": 0x00ffff, "aquamarine": 0x7fffd4, "azure": 0xf0ffff,
    "beige": 0xf5f5dc, "bisque": 0xffe4c4, "black": 0x000000, "blanchedalmond": 0xffebcd, "blue": 0x0000ff,
    "blueviolet": 0x8a2be2, "brown": 0xa52a2a, "burlywood": 0xdeb887, "cadetblue": 0x5f9ea0, "chartreuse": 0x7fff00,
    "chocolate": 0xd2691e, "coral": 0xff7f50, "cornflowerblue": 0x6495ed, "cornsilk": 0xfff8dc, "crimson": 0xdc143c,
    "cyan": 0x00ffff, "darkblue": 0x00008b, "darkcyan": 0x008b8b, "darkgoldenrod": 0xb8860b, "darkgray": 0xa9a9a9,
    "darkgreen": 0x006400, "darkgrey": 0xa9a9a9, "darkkhaki": 0xbdb76b, "darkmagenta": 0x8b008b,
    "darkolivegreen": 0x556b2f, "darkorange": 0xff8c00, "darkorchid": 0x9932cc, "darkred": 0x8b0000,
    "darksalmon": 0xe9967a, "darkseagreen": 0x8fbc8f, "darkslateblue": 0x483d8b, "darkslategray": 0x2f4f4f,
    "darkslategrey": 0x2f4f4f, "darkturquoise": 0x00ced1, "darkviolet": 0x9400d3, "deeppink": 0xff1493,
    "deepskyblue": 0x00bfff, "dimgray": 0x696969, "dimgrey": 0x696969, "dodgerblue": 0x1e90ff, "firebrick": 0xb22222,
    "floralwhite": 0xfffaf0, "forestgreen": 0x228b22, "fuchsia": 0xff00ff, "gainsboro": 0xdcdcdc,
    "ghostwhite": 0xf8f8ff, "gold": 0xffd700, "goldenrod": 0xdaa520, "gray": 0x808080, "green": 0x008000,
    "greenyellow": 0xadff2f, "grey": 0x808080, "honeydew": 0xf0fff0, "hotpink": 0xff69b4, "indianred": 0xcd5c5c,
    "indigo": 0x4b0082, "ivory": 0xfffff0, "khaki": 0xf0e68c, "lavender": 0xe6e6fa, "lavenderblush": 0xfff0f5,
    "lawngreen": 0x7cfc00, "lemonchiffon": 0xfffacd, "lightblue": 0xadd8e6, "lightcoral": 0xf08080,
    "lightcyan": 0xe0ffff, "lightgoldenrodyellow": 0xfafad2, "lightgray": 0xd3d3d3, "lightgreen": 0x90ee90,
    "lightgrey": 0xd3d3d3, "lightpink": 0xffb6c1, "lightsalmon": 0xffa07a, "lightseagreen": 0x20b2aa,
    "lightskyblue": 0x87cefa, "lightslategray": 0x778899, "lightslategrey": 0x778899, "lightsteelblue": 0xb0c4de,
    "lightyellow": 0xffffe0, "lime": 0x00ff00, "limegreen": 0x32cd32, "linen": 0xfaf0e6, "magenta": 0xff00ff,
    "maroon": 0x800000, "mediumaquamarine": 0x66cdaa, "mediumblue": 0x0000cd, "mediumorchid": 0xba55d3,
    "mediumpurple": 0x9370db, "mediumseagreen": 0x3cb371, "mediumslateblue": 0x7b68ee, "mediumspringgreen": 0x00fa9a,
    "mediumturquoise": 0x48d1cc, "mediumvioletred": 0xc71585, "midnightblue": 0x191970, "mintcream": 0xf5fffa,
    "mistyrose": 0xffe4e1, "moccasin": 0xffe4b5, "navajowhite": 0xffdead, "navy": 0x000080, "oldlace": 0xfdf5e6,
    "olive": 0x808000, "olivedrab": 0x6b8e23, "orange": 0xffa500, "orangered": 0xff4500, "orchid": 0xda70d6,
    "palegoldenrod": 0xeee8aa, "palegreen": 0x98fb98, "paleturquoise": 0xafeeee, "palevioletred": 0xdb7093,
    "papayawhip": 0xffefd5, "peachpuff": 0xffdab9, "peru": 0xcd853f, "pink": 0xffc0cb, "plum": 0xdda0dd,
    "powderblue": 0xb0e0e6, "purple": 0x800080, "rebeccapurple": 0x663399, "red": 0xff0000, "rosybrown": 0xbc8f8f,
    "royalblue": 0x4169e1, "saddlebrown": 0x8b4513, "salmon": 0xfa8072, "sandybrown": 0xf4a460, "seagreen": 0x2e8b57,
    "seashell": 0xfff5ee, "sienna": 0xa0522d, "silver": 0xc0c0c0, "skyblue": 0x87ceeb, "slateblue": 0x6a5acd,
    "slategray": 0x708090, "slategrey": 0x708090, "snow": 0xfffafa, "springgreen": 0x00ff7f, "steelblue": 0x4682b4,
    "tan": 0xd2b48c, "teal": 0x008080, "thistle": 0xd8bfd8, "tomato": 0xff6347, "turquoise": 0x40e0d0,
    "violet": 0xee82ee, "wheat": 0xf5deb3, "white": 0xffffff, "whitesmoke": 0xf5f5f5, "yellow": 0xffff00,
    "yellowgreen": 0x9acd32,
}
# Basic colour terms and the hue family each names; a hue family spans (from, to) degrees of the HSL wheel.
COLOUR_FAMILIES: dict[str, str] = {
    "red": "red", "orange": "orange", "yellow": "yellow", "green": "green", "cyan": "cyan", "aqua": "cyan",
    "blue": "blue", "purple": "purple", "violet": "purple", "magenta": "magenta", "fuchsia": "magenta",
    "black": "black", "white": "white", "grey": "grey", "gray": "grey",
}
HUE_FAMILIES: tuple[tuple[str, float, float], ...] = (
    ("red", 345.0, 15.0), ("orange", 15.0, 45.0), ("yellow", 45.0, 70.0), ("green", 70.0, 165.0),
    ("cyan", 165.0, 195.0), ("blue", 195.0, 255.0), ("purple", 255.0, 290.0), ("magenta", 290.0, 345.0),
)
GREY_SATURATION = 0.15  # below this (HSL) a colour reads as black, grey or white, whatever its hue
BLACK_LIGHTNESS, WHITE_LIGHTNESS = 0.15, 0.9  # of an unsaturated colour; a tint keeps its hue up to TINT_LIGHTNESS
TINT_LIGHTNESS = 0.97
SAME_COLOUR = 10 / 255  # per channel: a rendered colour within this of a named one is that colour
OPAQUE = 0.5  # a background more transparent than this shows the parent's, not the element's


@lru_cache(maxsize=4096)
def unit_colour(unit: str) -> tuple[tuple[float, float, float] | None, str | None]:
    """The colour a goal unit names exactly (a CSS name, spaces and case aside: "Light Blue") and the hue family
    it names (a basic colour term); (None, None) for anything else."""
    name = "".join(unit.lower().split())
    code = CSS_COLOURS.get(name)
    rgb = None if code is None else ((code >> 16) / 255, ((code >> 8) & 255) / 255, (code & 255) / 255)
    return rgb, COLOUR_FAMILIES.get(name)


def element_colours(element: DOMElement) -> tuple[tuple[float, float, float], ...]:
    """The colours an element shows: its background where opaque, its text colour where it has text (an SVG
    shape's fill is its background and an SVG text's its text colour, as the extraction reads them)."""
    out = []
    if element.bg_color[3] >= OPAQUE:
        out.append(tuple(element.bg_color[:3]))
    if element.text.strip():
        out.append(tuple(element.fg_color[:3]))
    return tuple(out)


def same_colour(a: tuple[float, float, float], b: tuple[float, float, float]) -> bool:
    return max(abs(x - y) for x, y in zip(a, b, strict=True)) <= SAME_COLOUR


def colour_matches(element: DOMElement, rgb: tuple[float, float, float] | None,
                   family: str | None) -> tuple[bool, bool]:
    """Whether ``element`` shows the exact colour ``rgb``, and, for a hue ``family``, whether it shows a shade of it
    or that exact colour (``unit_colour``'s two readings of one goal word)."""
    shown = element_colours(element)
    exact = rgb is not None and any(same_colour(rgb, c) for c in shown)
    return exact, family is not None and (exact or any(colour_family(c) == family for c in shown))


@lru_cache(maxsize=4096)
def colour_family(rgb: tuple[float, float, float]) -> str:
    """The basic colour term for ``rgb``: black, grey or white when unsaturated, else its hue's family."""
    hue, lightness, saturation = colorsys.rgb_to_hls(*rgb)
    if lightness <= BLACK_LIGHTNESS:
        return "black"
    if saturation < GREY_SATURATION or lightness >= TINT_LIGHTNESS:
        return "white" if lightness >= WHITE_LIGHTNESS else "grey"
    degrees = hue * 360.0
    for family, start, end in HUE_FAMILIES:
        if (start <= degrees < end) if start < end else (degrees >= start or degrees < end):
            return family
    return "red"
