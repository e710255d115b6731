!> The contact law of docs/model.md, section 2, split the way LAMMPS's GRANULAR package
!> splits a contact model into sub-models: normal (Hertz), damping (Wellmann-Wriggers) and
!> tangential (the paper's sliding friction, with its moment), one pure procedure each,
!> and one composed law, contact_law, that the pair loop and the walls both call.
!> The normal and damping sub-models come in two parts: a coefficient, computed once per
!> pair at each neighbour-list build (or per wall contact), and the force for an overlap.
!> Also the effective modulus (eq. 8) and the near-field force (eq. 5).
!> Procedures take vectors of any dimension nd (2 or 3; spins and moments have
!> 2 nd - 3 components) as explicit-shape dummies, and make no temporary whose size
!> depends on nd: inlined into the loops of pypack_integrate_2d/3d, nd is a constant.
module pypack_contact
  use pypack_kinds, only: dp
  implicit none (type, external)
  private
  public :: contact_state, tiny_slip
  public :: effective_modulus, nearfield_force
  public :: hertz_stiffness, hertz_force                ! normal
  public :: damping_coefficient, damping_force          ! damping
  public :: sliding_friction, friction_moment           ! tangential
  public :: contact_law                                 ! composed

  !> Sliding speeds below this (m/s) have no direction: no friction force (docs/model.md, section 2).
  real(dp), parameter :: tiny_slip = 1.0e-12_dp

  !> State that one contact carries from step to step, a slot per listed pair (the
  !> neighbour list's order, pypack_params' pair_table) that contact_law takes intent(inout).
  !> Empty today: the paper's sliding friction assumes continuous sliding, hence no
  !> contact history (docs/model.md, section 2). Tangential history will live here: the
  !> Mindlin spring displacement xi_t (nd components), which the tangential sub-model
  !> then updates from the sliding velocity and caps at the Coulomb limit. That change
  !> also has to carry the slots across list rebuilds (the list is rebuilt in a new order)
  !> and to give wall contacts slots of their own (today they pass a fresh one).
  type :: contact_state
  end type contact_state

contains

  !> E* = E_i E_j / (E_j (1 - nu_i^2) + E_i (1 - nu_j^2))  (paper eq. 8).
  pure function effective_modulus(e_i, nu_i, e_j, nu_j) result(estar)
    real(dp), intent(in) :: e_i, nu_i, e_j, nu_j
    real(dp) :: estar
    estar = e_i * e_j / (e_j * (1.0_dp - nu_i**2) + e_i * (1.0_dp - nu_j**2))
  end function effective_modulus

  !> Normal: Hertz stiffness k = (4/3) E* sqrt(r*)  (paper eq. 7, corrected: docs/model.md, section 6).
  pure function hertz_stiffness(estar, rstar) result(k)
    real(dp), intent(in) :: estar, rstar
    real(dp) :: k
    k = (4.0_dp / 3.0_dp) * estar * sqrt(rstar)
  end function hertz_stiffness

  !> Normal: Hertz elastic force k delta^(3/2) of an overlap delta > 0.
  pure function hertz_force(k, delta) result(f)
    real(dp), intent(in) :: k, delta
    real(dp) :: f
    f = k * delta * sqrt(delta)
  end function hertz_force

  !> Damping: Wellmann-Wriggers coefficient 2 xi sqrt(2 sqrt(r*) E* m*)  (paper eq. 10,
  !> docs/model.md, section 2), xi the damping ratio.
  pure function damping_coefficient(estar, rstar, mstar, xi) result(d)
    real(dp), intent(in) :: estar, rstar, mstar, xi
    real(dp) :: d
    d = 2.0_dp * xi * sqrt(2.0_dp * sqrt(rstar) * estar * mstar)
  end function damping_coefficient

  !> Damping: force d* ddelta/dt with d* = d delta^(1/4) (paper eq. 10); negative while
  !> the contact opens.
  pure function damping_force(d, delta, rate) result(f)
    real(dp), intent(in) :: d, delta, rate
    real(dp) :: f
    f = d * sqrt(sqrt(delta)) * rate
  end function damping_force

  !> Tangential: sliding friction F_t = mu_d F_n tau (paper eqs. 12-14), tau the direction
  !> of the contact points' tangential sliding velocity u (eq. 14 corrected: docs/model.md,
  !> section 6; u is the velocity of j's contact point relative to i's, without its normal
  !> part), so F_t on i opposes i's sliding relative to j. sliding is false, and F_t zero,
  !> when |u| <= tiny_slip: no direction.
  pure subroutine sliding_friction(nd, mu, fn, u, ft, sliding)
    integer, intent(in) :: nd
    real(dp), intent(in) :: mu, fn, u(nd)
    real(dp), intent(out) :: ft(nd)
    logical, intent(out) :: sliding
    real(dp) :: speed2
    speed2 = sum(u * u)
    sliding = speed2 > tiny_slip**2
    if (sliding) then
      ft = (mu * fn / sqrt(speed2)) * u
    else
      ft = 0.0_dp
    end if
  end subroutine sliding_friction

  !> Tangential: m = n x F_t, whose moments (paper eq. 15) are r_i m on i and r_j m on j;
  !> in 2D the component normal to the plane.
  pure subroutine friction_moment(nd, nvec, ft, m)
    integer, intent(in) :: nd
    real(dp), intent(in) :: nvec(nd), ft(nd)
    real(dp), intent(out) :: m(2 * nd - 3)
    if (nd == 2) then
      m(1) = nvec(1) * ft(2) - nvec(2) * ft(1)
    else
      m(1) = nvec(2) * ft(3) - nvec(3) * ft(2)
      m(2) = nvec(3) * ft(1) - nvec(1) * ft(3)
      m(3) = nvec(1) * ft(2) - nvec(2) * ft(1)
    end if
  end subroutine friction_moment

  !> The law of one contact (docs/model.md, section 2): force fvec on i, and with
  !> moments mvec = n x F_t (else 0), of a contact with unit normal nvec from i to j,
  !> overlap delta > 0 (eq. 9 with its sign corrected, docs/model.md, section 6) and its
  !> rate ddelta/dt, Hertz stiffness k (hertz_stiffness), damping coefficient d
  !> (damping_coefficient), friction coefficient mu and the contact points' tangential
  !> sliding velocity u (read only when mu > 0). The force on j is -fvec, for a wall
  !> nothing.
  !> F_n = max(0, elastic + damping): the clamp keeps the damping from pulling the
  !> particles together while they separate (no cohesion); no friction while F_n = 0.
  !> state is the contact's own slot (see contact_state), unused today.
  pure subroutine contact_law(nd, nvec, delta, rate, k, d, mu, u, moments, state, fvec, mvec)
    integer, intent(in) :: nd
    real(dp), intent(in) :: nvec(nd), delta, rate, k, d, mu, u(nd)
    logical, intent(in) :: moments
    type(contact_state), intent(inout) :: state
    real(dp), intent(out) :: fvec(nd), mvec(2 * nd - 3)
    real(dp) :: fn, ft(3)          ! ft(1:nd); a fixed size: no temporary on the heap
    logical :: sliding

    fn = max(0.0_dp, hertz_force(k, delta) + damping_force(d, delta, rate))
    fvec = -fn * nvec
    mvec = 0.0_dp
    if (mu > 0.0_dp .and. fn > 0.0_dp) then
      call sliding_friction(nd, mu, fn, u, ft, sliding)
      if (sliding) then
        fvec = fvec + ft(1:nd)
        if (moments) call friction_moment(nd, nvec, ft, mvec)
      end if
    end if
    ! Sliding friction keeps no history: nothing to record (an empty state). A Mindlin
    ! spring updates its displacement in state here.
    state = contact_state()
  end subroutine contact_law

  !> Near-field force magnitude along n_ij (towards j), paper eq. 5:
  !> alpha1 d^-beta1 - alpha2 d^-beta2 (alpha1 attracts, alpha2 repels).
  pure function nearfield_force(d, alpha1, beta1, alpha2, beta2) result(f)
    real(dp), intent(in) :: d, alpha1, beta1, alpha2, beta2
    real(dp) :: f
    f = alpha1 * d**(-beta1) - alpha2 * d**(-beta2)
  end function nearfield_force
end module pypack_contact
