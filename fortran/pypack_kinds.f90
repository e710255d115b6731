!> Kinds, constants and status codes shared by every module of the compiled core.
module pypack_kinds
  use, intrinsic :: iso_fortran_env, only: dp => real64
  implicit none (type, external)
  private
  public :: dp, pi
  public :: status_ok, status_nonfinite, status_overlap, status_rsa_saturated, &
            status_invalid_input, status_unsupported, status_capacity, &
            status_interrupted

  real(dp), parameter :: pi = 3.141592653589793238462643383279502884_dp

  ! Status codes returned by every library procedure (never `stop`). pypack/native/status.py
  ! holds the same table (class Status) and turns each code into a typed Python
  ! exception; tests/test_core_api.py checks that both tables agree.
  integer, parameter :: status_ok = 0
  integer, parameter :: status_nonfinite = 1       !< a position or velocity became NaN/Inf
  integer, parameter :: status_overlap = 2         !< an overlap passed the bound: step too large
  integer, parameter :: status_rsa_saturated = 3   !< RSA could not reach the requested density
  integer, parameter :: status_invalid_input = 4   !< sizes, radii or scalars out of range
  integer, parameter :: status_unsupported = 5     !< a requested scheme is not implemented
  integer, parameter :: status_capacity = 6        !< an output buffer is too small: grow it, call again
  integer, parameter :: status_interrupted = 7     !< the caller's progress callback asked to stop
end module pypack_kinds
