!> MRG32k3a (L'Ecuyer 1999) uniform generator and a truncated normal sampler.
!> Integer arithmetic stays below 2**53, so no overflow occurs and the stream is the
!> same on every compiler and machine. The six state words come from Python
!> (numpy SeedSequence) and go back to it, so a pack's stream continues across layers.
module pypack_random
  use, intrinsic :: iso_fortran_env, only: int64
  use pypack_kinds, only: dp, pi
  implicit none (type, external)
  private
  public :: rng_uniform, rng_truncated_normal, rng_valid_state

  integer(int64), parameter :: m1 = 4294967087_int64, m2 = 4294944443_int64
  integer(int64), parameter :: a12 = 1403580_int64, a13 = 810728_int64
  integer(int64), parameter :: a21 = 527612_int64, a23 = 1370589_int64
  real(dp), parameter :: norm = 1.0_dp / (real(m1, dp) + 1.0_dp)

contains

  !> True when the state is a valid MRG32k3a seed.
  pure logical function rng_valid_state(s)
    integer(int64), intent(in) :: s(6)
    rng_valid_state = all(s(1:3) >= 0 .and. s(1:3) < m1) .and. all(s(4:6) >= 0 .and. s(4:6) < m2) &
                      .and. any(s(1:3) /= 0) .and. any(s(4:6) /= 0)
  end function rng_valid_state

  !> Uniform deviate in (0, 1).
  subroutine rng_uniform(s, u)
    integer(int64), intent(inout) :: s(6)
    real(dp), intent(out) :: u
    integer(int64) :: p1, p2
    p1 = modulo(a12 * s(2) - a13 * s(1), m1)
    s(1:2) = s(2:3)
    s(3) = p1
    p2 = modulo(a21 * s(6) - a23 * s(4), m2)
    s(4:5) = s(5:6)
    s(6) = p2
    if (p1 > p2) then
      u = real(p1 - p2, dp) * norm
    else
      u = real(p1 - p2 + m1, dp) * norm
    end if
  end subroutine rng_uniform

  !> Standard normal deviate (Box-Muller, one of the pair).
  subroutine rng_normal(s, z)
    integer(int64), intent(inout) :: s(6)
    real(dp), intent(out) :: z
    real(dp) :: u1, u2
    call rng_uniform(s, u1)
    call rng_uniform(s, u2)
    z = sqrt(-2.0_dp * log(u1)) * cos(2.0_dp * pi * u2)
  end subroutine rng_normal

  !> Normal(mean, std) deviate restricted to [lo, hi], exactly: by rejection from the
  !> untruncated law (each draw costs 1/P(lo <= X <= hi) normal deviates on average).
  subroutine rng_truncated_normal(s, mean, std, lo, hi, x)
    integer(int64), intent(inout) :: s(6)
    real(dp), intent(in) :: mean, std, lo, hi
    real(dp), intent(out) :: x
    real(dp) :: z
    if (std <= 0.0_dp) then
      x = min(max(mean, lo), hi)
      return
    end if
    do
      call rng_normal(s, z)
      x = mean + std * z
      if (x >= lo .and. x <= hi) exit
    end do
  end subroutine rng_truncated_normal
end module pypack_random
