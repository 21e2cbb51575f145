"""Reals written to STEP and IGES text with every bit of the float64.

OpenCascade's writers print reals with 12 (STEP) or 10 (IGES) significant
digits, which moves control points and weights by up to 5e-12 relative
(measured: a weight sqrt(2)/2 came back from IGES 2.6e-10 off). Both writers
format through an ``Interface_FloatWriter``; the exporters write the model
with their own ``StepData_StepWriter`` / ``IGESData_IGESWriter`` (what
``WriteStream`` / ``Write`` do inside) after switching it to formats with 17
significant digits, so every value reads back to the same double.
Zero suppression stays off: OpenCascade's suppression of trailing zeros cuts
the exponent off these longer numbers.
"""

from __future__ import annotations

from OCP.Interface import Interface_FloatWriter

#: Outside ``RANGE``: 17 significant digits in exponent form (always has a '.', a valid STEP/IGES real).
MAIN_FORMAT = "%.16E"
#: Inside ``RANGE``: fixed point with 17 decimals (at least 17 significant digits there).
RANGE_FORMAT = "%.17f"
RANGE = (0.1, 1000.0)


def exact_reals(writer: Interface_FloatWriter) -> None:
    """Set ``writer`` to print every float64 so that it reads back exactly."""
    writer.SetFormat(MAIN_FORMAT, True)
    writer.SetFormatForRange(RANGE_FORMAT, *RANGE)
    writer.SetZeroSuppress(False)
