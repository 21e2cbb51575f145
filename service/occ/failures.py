"""OpenCascade's failures as OCP raises them: catch :data:`OCC_FAILURES`, never ``Standard_Failure`` alone."""

from __future__ import annotations

from OCP.Standard import (
    Standard_ConstructionError,
    Standard_DimensionError,
    Standard_DomainError,
    Standard_Failure,
    Standard_NullObject,
    Standard_NumericError,
    Standard_OutOfRange,
    Standard_RangeError,
    Standard_TypeMismatch,
)
from OCP.StdFail import StdFail_NotDone

#: OpenCascade's failures as OCP raises them. OCP makes each ``Standard_*`` exception a plain Python
#: ``Exception`` subclass, not a subclass of ``Standard_Failure`` (measured with OCP 7.9.3:
#: ``Standard_DomainError.__mro__`` is ``(Standard_DomainError, Exception, ...)``), so catching
#: ``Standard_Failure`` alone lets ``Geom_BSplineSurface::Segment``'s domain error through.
OCC_FAILURES: tuple[type[Exception], ...] = (
    Standard_Failure, Standard_DomainError, Standard_ConstructionError, Standard_DimensionError, Standard_RangeError,
    Standard_OutOfRange, Standard_NullObject, Standard_NumericError, Standard_TypeMismatch, StdFail_NotDone,
)
