!> The contact law of docs/model.md, section 2, split the way LAMMPS's GRANULAR package
!> splits a contact model into sub-models: normal (Hertz), damping (Wellmann-Wriggers),
!> tangential (the paper's sliding friction, or a Mindlin spring with history) and
!> rolling (none, or a spring-dashpot-slider), one pure procedure each, and one composed
!> law, contact_law, that the pair loop and the walls both call.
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
  public :: sliding_friction, mindlin_friction, friction_moment   ! tangential
  public :: sds_rolling                                 ! rolling
  public :: contact_law                                 ! composed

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
    real(dp) :: normal_part, length, projected, fmag
    normal_part = sum(slip * nvec)
    if (abs(normal_part) * kt > frame_tolerance * fcrit) then
      length = sqrt(sum(slip * slip))
      slip = slip - normal_part * nvec
      projected = sqrt(sum(slip * slip))
      if (projected > 0.0_dp) then
        slip = slip * (length / projected)
      else
        slip = 0.0_dp
      end if
    end if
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
    real(dp) :: normal_part, length, projected, fmag
    normal_part = sum(roll * nvec)
    if (abs(normal_part) * k_roll > frame_tolerance * fcrit) then
      length = sqrt(sum(roll * roll))
      roll = roll - normal_part * nvec
      projected = sqrt(sum(roll * roll))
      if (projected > 0.0_dp) then
        roll = roll * (length / projected)
      else
        roll = 0.0_dp
      end if
    end if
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

  !> The law of one contact (docs/model.md, section 2): force fvec on i, and with
  !> moments mvec = n x F_t (else 0), of a contact with unit normal nvec from i to j,
  !> overlap delta > 0 (eq. 9 with its sign corrected, docs/model.md, section 6) and its
  !> rate ddelta/dt, Hertz stiffness k (hertz_stiffness), damping coefficient d
  !> (damping_coefficient), the contact points' tangential sliding velocity u (read only
  !> when law%mu > 0) and, with rolling resistance, the rolling velocity vroll and r*.
  !> The force on j is -fvec, for a wall nothing; the tangential moments are r_i mvec on
  !> i and r_j mvec on j (eq. 15), the rolling moment mroll on i and -mroll on j.
  !> F_n = max(0, elastic + damping): the clamp keeps the damping from pulling the
  !> particles together while they separate (no cohesion). Sliding friction acts only
  !> while F_n > 0; the Mindlin spring and the rolling resistance are capped at mu F_n.
  !> slip and roll are the contact's history (mindlin_friction, sds_rolling); with the
  !> paper's sliding friction and no rolling resistance they are not touched.
  pure subroutine contact_law(nd, law, nvec, delta, rate, k, d, u, vroll, rstar, moments, &
                              slip, roll, fvec, mvec, mroll)
    integer, intent(in) :: nd
    type(contact_model), intent(in) :: law
    real(dp), intent(in) :: nvec(nd), delta, rate, k, d, u(nd), vroll(nd), rstar
    logical, intent(in) :: moments
    real(dp), intent(inout) :: slip(nd), roll(nd)
    real(dp), intent(out) :: fvec(nd), mvec(2 * nd - 3), mroll(2 * nd - 3)
    real(dp) :: fn, fdamp, ft(3), fr(3)   ! ft(1:nd); a fixed size: no temporary on the heap
    logical :: sliding

    fdamp = damping_force(d, delta, rate)
    fn = max(0.0_dp, hertz_force(k, delta) + fdamp)
    fvec = -fn * nvec
    mvec = 0.0_dp
    mroll = 0.0_dp
    if (law%mu > 0.0_dp) then
      if (law%tangential == tangential_sliding) then
        if (fn > 0.0_dp) then
          call sliding_friction(nd, law%mu, fn, u, ft, sliding)
          if (sliding) then
            fvec = fvec + ft(1:nd)
            if (moments) call friction_moment(nd, nvec, ft, mvec)
          end if
        end if
      else
        ! k_t = 8 G* a, a = sqrt(delta r*) (Hertz), = kt_ratio k sqrt(delta); the
        ! tangential damping is x_gamma,t times the normal one, d delta^(1/4).
        call mindlin_friction(nd, nvec, law%kt_ratio * k * sqrt(delta), &
                              law%damping_t * d * sqrt(sqrt(delta)), law%mu * fn, u, &
                              law%dt, slip, ft)
        fvec = fvec + ft(1:nd)
        if (moments) call friction_moment(nd, nvec, ft, mvec)
      end if
    end if
    if (law%rolling == rolling_sds .and. law%mu_roll > 0.0_dp) then
      call sds_rolling(nd, nvec, law%k_roll, law%gamma_roll, law%mu_roll * fn, vroll, &
                       law%dt, roll, fr)
      call friction_moment(nd, nvec, fr, mroll)
      mroll = -rstar * mroll
    end if
  end subroutine contact_law

  !> Near-field force magnitude along n_ij (towards j), paper eq. 5:
  !> alpha1 d^-beta1 - alpha2 d^-beta2 (alpha1 attracts, alpha2 repels).
  pure function nearfield_force(d, alpha1, beta1, alpha2, beta2) result(f)
    real(dp), intent(in) :: d, alpha1, beta1, alpha2, beta2
    real(dp) :: f
    f = alpha1 * d**(-beta1) - alpha2 * d**(-beta2)
  end function nearfield_force
end module pypack_contact
