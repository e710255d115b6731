!> The contact law of docs/model.md, section 2, split the way LAMMPS's GRANULAR package
!> splits a contact model into sub-models: normal (Hertz), damping (Wellmann-Wriggers),
!> tangential (the paper's sliding friction, or a Mindlin spring with history) and
!> rolling (none, or a spring-dashpot-slider), one pure procedure each. The law composed of
!> them, contact_law, which the pair loop and the walls both call, is compiled with the
!> time loop for each dimension (pypack_integrate.inc), so that even where it is not
!> inlined its vectors have a constant length.
!> The normal and damping sub-models come in two parts: a coefficient, computed once per
!> pair at each neighbour-list build (or per wall contact), and the force for an overlap.
!> Also the effective moduli (eq. 8) and the near-field force (eq. 5).
!> Procedures take vectors of any dimension nd (2 or 3; spins and moments have
!> 2 nd - 3 components) as explicit-shape dummies, and make no temporary whose size
!> depends on nd: inlined into the loops of pypack_integrate_2d/3d, nd is a constant.
module pypack_contact
  use pypack_kinds, only: dp
  implicit none (type, external)
  private
  public :: contact_model, tiny_slip
  public :: tangential_sliding, tangential_mindlin, rolling_none, rolling_sds
  public :: effective_modulus, effective_shear_modulus, nearfield_force
  public :: hertz_stiffness, hertz_force                ! normal
  public :: damping_coefficient, damping_force          ! damping
  public :: normal_force                                ! normal + damping
  public :: sliding_friction, mindlin_friction, friction_moment   ! tangential
  public :: sds_rolling                                 ! rolling

  !> Sliding speeds below this (m/s) have no direction: no friction force (docs/model.md, section 2).
  real(dp), parameter :: tiny_slip = 1.0e-12_dp
  !> A history vector whose normal part exceeds this fraction of its Coulomb limit is
  !> turned into the tangent plane (LAMMPS's criterion, docs/model.md, section 2).
  real(dp), parameter :: frame_tolerance = 1.0e-10_dp

  integer, parameter :: tangential_sliding = 0   !< the paper's continuous sliding (eqs. 12-14)
  integer, parameter :: tangential_mindlin = 1   !< Mindlin no-slip spring with history
  integer, parameter :: rolling_none = 0
  integer, parameter :: rolling_sds = 1          !< spring-dashpot-slider rolling resistance

  !> The tangential and rolling sub-models of one kind of contact (particle-particle or
  !> particle-wall), fixed for a stage (docs/model.md, section 2).
  type :: contact_model
    integer :: tangential = tangential_sliding
    integer :: rolling = rolling_none
    real(dp) :: mu = 0.0_dp          !< friction coefficient (sliding: mu_d; Mindlin: Coulomb limit)
    real(dp) :: kt_ratio = 0.0_dp    !< Mindlin k_t = 8 G* a = kt_ratio k sqrt(delta): 6 G* / E*
    real(dp) :: damping_t = 1.0_dp   !< Mindlin tangential damping / normal damping (x_gamma,t)
    real(dp) :: k_roll = 0.0_dp      !< rolling stiffness, N/m
    real(dp) :: gamma_roll = 0.0_dp  !< rolling damping, N s/m
    real(dp) :: mu_roll = 0.0_dp     !< rolling friction coefficient
    real(dp) :: dt = 0.0_dp          !< time step, s (history increments)
  end type contact_model

contains

  !> E* = E_i E_j / (E_j (1 - nu_i^2) + E_i (1 - nu_j^2))  (paper eq. 8).
  pure function effective_modulus(e_i, nu_i, e_j, nu_j) result(estar)
    real(dp), intent(in) :: e_i, nu_i, e_j, nu_j
    real(dp) :: estar
    estar = e_i * e_j / (e_j * (1.0_dp - nu_i**2) + e_i * (1.0_dp - nu_j**2))
  end function effective_modulus

  !> G* = 1 / ((2 - nu_i) / G_i + (2 - nu_j) / G_j), G = E / (2 (1 + nu)): the shear
  !> modulus of Mindlin's tangential stiffness k_t = 8 G* a (docs/model.md, section 2).
  pure function effective_shear_modulus(e_i, nu_i, e_j, nu_j) result(gstar)
    real(dp), intent(in) :: e_i, nu_i, e_j, nu_j
    real(dp) :: gstar
    gstar = 1.0_dp / (2.0_dp * (2.0_dp - nu_i) * (1.0_dp + nu_i) / e_i &
                      + 2.0_dp * (2.0_dp - nu_j) * (1.0_dp + nu_j) / e_j)
  end function effective_shear_modulus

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

  !> Normal + damping: F_n = max(0, Hertz + damping) of an overlap delta > 0 with rate
  !> ddelta/dt (docs/model.md, section 2): the clamp keeps the damping from pulling the
  !> particles together while they separate (no cohesion).
  pure function normal_force(k, d, delta, rate) result(fn)
    real(dp), intent(in) :: k, d, delta, rate
    real(dp) :: fn
    fn = max(0.0_dp, hertz_force(k, delta) + damping_force(d, delta, rate))
  end function normal_force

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

  !> Tangential: the Mindlin no-slip spring with history (docs/model.md, section 2; LAMMPS's
  !> `tangential mindlin NULL x_gamma_t mu`). slip is the contact's history: the
  !> tangential displacement of i's contact point relative to j's, m. Each step it is
  !> first turned into the tangent plane of the current normal, its length kept, then
  !> advanced by -u dt (u: j's contact point relative to i's, as in sliding_friction).
  !> F_t = -k_t slip + eta_t u on i, with k_t = 8 G* a and eta_t the tangential damping;
  !> where |F_t| > fcrit = mu |F_n| the force is scaled to fcrit and slip set to the
  !> displacement that gives it (so a slipping contact holds its Coulomb force).
  pure subroutine mindlin_friction(nd, nvec, kt, eta_t, fcrit, u, dt, slip, ft)

    integer, intent(in) :: nd
    real(dp), intent(in) :: nvec(nd), kt, eta_t, fcrit, u(nd), dt
    real(dp), intent(inout) :: slip(nd)
    real(dp), intent(out) :: ft(nd)
    real(dp) :: fmag
    call turn_into_plane(nd, nvec, kt, fcrit, slip)
    slip = slip - dt * u
    ft = -kt * slip + eta_t * u
    fmag = sqrt(sum(ft * ft))
    if (fmag > fcrit) then
      if (any(abs(slip) > 0.0_dp)) then
        ft = ft * (fcrit / fmag)
        slip = (eta_t * u - ft) / kt
      else
        ft = 0.0_dp
      end if
    end if
  end subroutine mindlin_friction

  !> A history vector h (a spring's displacement) turned into the tangent plane of the
  !> current normal with its length kept, where its normal part, times the spring's
  !> stiffness, exceeds frame_tolerance of the Coulomb limit fcrit (LAMMPS's rule); 0 if
  !> it has no tangential part.
  pure subroutine turn_into_plane(nd, nvec, stiffness, fcrit, h)
    integer, intent(in) :: nd
    real(dp), intent(in) :: nvec(nd), stiffness, fcrit
    real(dp), intent(inout) :: h(nd)
    real(dp) :: normal_part, length2, projected2
    normal_part = sum(h * nvec)
    if (abs(normal_part) * stiffness > frame_tolerance * fcrit) then
      length2 = sum(h * h)
      h = h - normal_part * nvec
      projected2 = sum(h * h)              ! |h|^2 - (h . n)^2 up to rounding
      if (projected2 > 0.0_dp) then
        h = h * sqrt(length2 / projected2)
      else
        h = 0.0_dp
      end if
    end if
  end subroutine turn_into_plane

  !> Rolling: the spring-dashpot-slider resistance (docs/model.md, section 2; LAMMPS's
  !> `rolling sds k_roll gamma_roll mu_roll`). vroll is the rolling velocity
  !> r* (w_i - w_j) x (-n) (n from i to j), roll its history (the rolling displacement,
  !> m), turned into the tangent plane and advanced by vroll dt like slip in
  !> mindlin_friction. The rolling force F_r = -k_roll roll - gamma_roll vroll is capped
  !> at fcrit = mu_roll |F_n| with the same rescaling; it acts only through the moment
  !> -r* (n x F_r) on i and its opposite on j (composed in contact_law).
  pure subroutine sds_rolling(nd, nvec, k_roll, gamma_roll, fcrit, vroll, dt, roll, fr)

    integer, intent(in) :: nd
    real(dp), intent(in) :: nvec(nd), k_roll, gamma_roll, fcrit, vroll(nd), dt
    real(dp), intent(inout) :: roll(nd)
    real(dp), intent(out) :: fr(nd)
    real(dp) :: fmag
    call turn_into_plane(nd, nvec, k_roll, fcrit, roll)
    roll = roll + dt * vroll
    fr = -k_roll * roll - gamma_roll * vroll
    fmag = sqrt(sum(fr * fr))
    if (fmag > fcrit) then
      if (any(abs(roll) > 0.0_dp)) then
        fr = fr * (fcrit / fmag)
        roll = -(fr + gamma_roll * vroll) / k_roll
      else
        fr = 0.0_dp
      end if
    end if
  end subroutine sds_rolling

  !> Near-field force magnitude along n_ij (towards j), paper eq. 5:
  !> alpha1 d^-beta1 - alpha2 d^-beta2 (alpha1 attracts, alpha2 repels).
  pure function nearfield_force(d, alpha1, beta1, alpha2, beta2) result(f)
    real(dp), intent(in) :: d, alpha1, beta1, alpha2, beta2
    real(dp) :: f
    f = alpha1 * d**(-beta1) - alpha2 * d**(-beta2)
  end function nearfield_force
end module pypack_contact
