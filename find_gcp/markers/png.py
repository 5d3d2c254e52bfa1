"""PNG output: a page rasterised at a given DPI, with the DPI stored in the file (pHYs).

Image programs and print dialogs that honour the stored resolution print the marker at its
size; the scale bar on the page shows when one did not.
"""

from __future__ import annotations

import io

from PIL import Image

from ..errors import ConfigError
from .drawing import Page
from .render import rasterise

#: a page larger than this many pixels is almost surely a unit mistake (e.g. --size-cm 3000)
MAX_PIXELS = 400_000_000


def png_bytes(page: Page, dpi: float) -> bytes:
    if not dpi > 0:
        raise ConfigError(f"--dpi must be positive, got {dpi:g}")
    pixels = page.width_mm * page.height_mm * (dpi / 25.4) ** 2
    if pixels > MAX_PIXELS:
        raise ConfigError(f"a {page.width_mm:.0f} x {page.height_mm:.0f} mm page at {dpi:g} dpi would be "
                          f"{pixels / 1e6:.0f} megapixels; use a lower --dpi or PDF/SVG output")
    image = Image.fromarray(rasterise(page, dpi))  # uint8 2-D: 8-bit greyscale ("L")
    buf = io.BytesIO()
    image.save(buf, format="PNG", dpi=(dpi, dpi), optimize=False)
    return buf.getvalue()
