!> Contact laws of docs/model.md, section 2, one pure procedure each (effective modulus, normal
!> elastic, normal damping, near-field), in the way LAMMPS's GRANULAR package splits a
!> contact.
module pypack_contact
  use pypack_kinds, only: dp
  implicit none (type, external)
  private
  public :: effective_modulus, hertz_elastic, hertz_damping, normal_force, nearfield_force

contains

  !> E* = E_i E_j / (E_j (1 - nu_i^2) + E_i (1 - nu_j^2))  (paper eq. 8).
  pure function effective_modulus(e_i, nu_i, e_j, nu_j) result(estar)
    real(dp), intent(in) :: e_i, nu_i, e_j, nu_j
    real(dp) :: estar
    estar = e_i * e_j / (e_j * (1.0_dp - nu_i**2) + e_i * (1.0_dp - nu_j**2))
  end function effective_modulus

  !> Hertz elastic normal force (4/3) E* sqrt(r*) delta^(3/2)  (paper eq. 7, corrected: docs/model.md, section 6).
  pure function hertz_elastic(delta, estar, rstar) result(f)
    real(dp), intent(in) :: delta, estar, rstar
    real(dp) :: f
    f = (4.0_dp / 3.0_dp) * estar * sqrt(rstar) * delta * sqrt(delta)
  end function hertz_elastic

  !> Wellmann-Wriggers damping coefficient d* = 2 xi sqrt(2 sqrt(r*) E* m*) delta^(1/4).
  pure function hertz_damping(delta, estar, rstar, mstar, xi) result(dstar)
    real(dp), intent(in) :: delta, estar, rstar, mstar, xi
    real(dp) :: dstar
    dstar = 2.0_dp * xi * sqrt(2.0_dp * sqrt(rstar) * estar * mstar) * sqrt(sqrt(delta))
  end function hertz_damping

  !> Normal force magnitude F_n = elastic + d* ddelta/dt, clamped at >= 0: the damping
  !> never pulls particles together while they separate (no cohesion).
  pure function normal_force(delta, delta_rate, estar, rstar, mstar, xi) result(fn)
    real(dp), intent(in) :: delta, delta_rate, estar, rstar, mstar, xi
    real(dp) :: fn
    fn = max(0.0_dp, hertz_elastic(delta, estar, rstar) &
                     + hertz_damping(delta, estar, rstar, mstar, xi) * delta_rate)
  end function normal_force

  !> Near-field force magnitude along n_ij (towards j), paper eq. 5:
  !> alpha1 d^-beta1 - alpha2 d^-beta2 (alpha1 attracts, alpha2 repels).
  pure function nearfield_force(d, alpha1, beta1, alpha2, beta2) result(f)
    real(dp), intent(in) :: d, alpha1, beta1, alpha2, beta2
    real(dp) :: f
    f = alpha1 * d**(-beta1) - alpha2 * d**(-beta2)
  end function nearfield_force
end module pypack_contact
