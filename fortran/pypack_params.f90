!> The scalars of one settling stage, gathered once by the API layer.
!> Feature switches (rotations, friction, drag, near-field) are fixed here, outside the
!> step loop, so that each scene pays only for the physics it has (docs/model.md, section 3).
!> The f2py routine settle takes them as one real and one integer parameter array, whose
!> slots are the rp_* and ip_* constants below (exported to Python by settle_slots in
!> pypack_core_api.f90); params_from_arrays unpacks them.
module pypack_params
  use, intrinsic :: iso_c_binding, only: c_int
  use pypack_kinds, only: dp
  use pypack_contact, only: contact_model, effective_modulus, effective_shear_modulus, &
                            tangential_sliding, tangential_mindlin, rolling_none, rolling_sds
  implicit none (type, external)
  private
  public :: settle_params, pair_table, thread_block, progress_callback, params_from_arrays
  public :: integrator_algorithm2, integrator_forward_euler
  public :: rp_box, rp_period, rp_cylinder_radius, rp_density, rp_young, rp_poisson, &
            rp_young_wall, rp_poisson_wall, rp_damping, rp_friction, rp_wall_friction, &
            rp_gravity, rp_drag, rp_vfluid, rp_alpha1, rp_beta1, rp_alpha2, rp_beta2, &
            rp_cutoff, rp_dt, rp_skin, rp_max_overlap, rp_ke_stop, rp_tangential_damping, &
            rp_rolling_stiffness, rp_rolling_damping, rp_rolling_friction, n_real_params
  public :: ip_nsteps, ip_check_every, ip_nthreads, ip_integrator, ip_n_held, &
            ip_ke_stop_from, ip_tangential, ip_rolling, n_int_params

  integer, parameter :: integrator_algorithm2 = 0      !< paper's Algorithm 2: x(t+dt) = x(t) + dt v(t+dt)
  integer, parameter :: integrator_forward_euler = 1   !< eq. 21 read literally: x(t+dt) = x(t) + dt v(t)

  ! Slots (1-based) of the real parameter array; a vector takes the slots up to the next
  ! constant. SI units; the material's E and nu are turned into E* here (paper eq. 8).
  integer, parameter :: rp_box = 1               !< (3) domain lengths along the lateral axes
  integer, parameter :: rp_period = 4            !< (3) period of each axis (0: open)
  integer, parameter :: rp_cylinder_radius = 7   !< R of a vertical cylinder (0: box)
  integer, parameter :: rp_density = 8
  integer, parameter :: rp_young = 9             !< particles' E and nu
  integer, parameter :: rp_poisson = 10
  integer, parameter :: rp_young_wall = 11       !< walls' E and nu
  integer, parameter :: rp_poisson_wall = 12
  integer, parameter :: rp_damping = 13          !< xi
  integer, parameter :: rp_friction = 14         !< mu_d between particles
  integer, parameter :: rp_wall_friction = 15    !< mu_d against the walls
  integer, parameter :: rp_gravity = 16
  integer, parameter :: rp_drag = 17
  integer, parameter :: rp_vfluid = 18           !< (3) fluid velocity
  integer, parameter :: rp_alpha1 = 21           !< near-field law (paper eq. 5)
  integer, parameter :: rp_beta1 = 22
  integer, parameter :: rp_alpha2 = 23
  integer, parameter :: rp_beta2 = 24
  integer, parameter :: rp_cutoff = 25
  integer, parameter :: rp_dt = 26
  integer, parameter :: rp_skin = 27
  integer, parameter :: rp_max_overlap = 28      !< bound on delta / min(r_i, r_j)
  integer, parameter :: rp_ke_stop = 29
  integer, parameter :: rp_tangential_damping = 30   !< Mindlin x_gamma,t
  integer, parameter :: rp_rolling_stiffness = 31    !< sds k_roll, N/m
  integer, parameter :: rp_rolling_damping = 32      !< sds gamma_roll, N s/m
  integer, parameter :: rp_rolling_friction = 33     !< sds mu_roll
  integer, parameter :: n_real_params = 33
  ! Slots of the integer parameter array.
  integer, parameter :: ip_nsteps = 1
  integer, parameter :: ip_check_every = 2       !< steps between progress calls (0: none)
  integer, parameter :: ip_nthreads = 3
  integer, parameter :: ip_integrator = 4
  integer, parameter :: ip_n_held = 5
  integer, parameter :: ip_ke_stop_from = 6
  integer, parameter :: ip_tangential = 7        !< 0 sliding, 1 Mindlin (pypack_contact)
  integer, parameter :: ip_rolling = 8           !< 0 none, 1 sds
  integer, parameter :: n_int_params = 8

  type :: settle_params
    real(dp) :: box(3) = 0.0_dp          !< domain lengths (L, B) along the lateral axes, m
    real(dp) :: period(3) = 0.0_dp       !< period of each axis, m (0: open; lateral only)
    real(dp) :: cylinder_radius = 0.0_dp !< R of a vertical cylinder through x = y = 0, m (0: box)
    real(dp) :: density = 1000.0_dp      !< rho, kg/m^3
    real(dp) :: estar = 0.0_dp           !< particle-particle E*, Pa (paper eq. 8)
    real(dp) :: estar_wall = 0.0_dp      !< particle-wall E*, Pa
    real(dp) :: damping = 0.0_dp         !< xi, Wellmann-Wriggers damping ratio
    real(dp) :: friction = 0.0_dp        !< mu_d, sliding friction coefficient
    real(dp) :: wall_friction = 0.0_dp   !< mu_d against the walls
    real(dp) :: gravity = 0.0_dp         !< g, m/s^2, along -(last axis)
    real(dp) :: drag = 0.0_dp            !< c_fluid, N s/m
    real(dp) :: vfluid(3) = 0.0_dp       !< fluid velocity, m/s
    real(dp) :: alpha1 = 0.0_dp, beta1 = 0.0_dp, alpha2 = 0.0_dp, beta2 = 0.0_dp
    real(dp) :: cutoff = 0.0_dp          !< near-field cut-off on the centre distance, m
    real(dp) :: dt = 0.0_dp              !< time step, s
    real(dp) :: skin = 0.0_dp            !< Verlet skin, m
    real(dp) :: max_overlap = 0.1_dp     !< bound on delta / min(r_i, r_j) before status_overlap
    real(dp) :: ke_stop = 0.0_dp         !< end the stage when KE per particle < this, J (0: off)
    integer :: ke_stop_from = 0          !< ... tested only from this step on (a layer's fall)
    integer :: n_held = 0                !< the last n_held particles are held fixed (active zone)
    integer :: integrator = integrator_algorithm2
    integer :: nthreads = 1
    logical :: rotations = .false.
    logical :: use_friction = .false.    !< particle-particle friction (wall: wall_friction > 0)
    logical :: use_drag = .false.
    logical :: use_nearfield = .false.
    logical :: periodic = .false.        !< some lateral axis is periodic: minimum images
    logical :: cylinder = .false.        !< curved wall instead of the lateral planes (3D)
    type(contact_model) :: pair_law      !< tangential and rolling sub-models between particles
    type(contact_model) :: wall_law      !< ... and against the walls
    logical :: history = .false.         !< some contact keeps a history (Mindlin or rolling)
    logical :: use_rolling = .false.     !< rolling resistance (needs rotations)
  end type settle_params

  !> Per listed pair, in the neighbour list's order (slot k of row i is pair (i, items(k))):
  !> the law's coefficients, computed at each list build (docs/model.md, section 2), and
  !> the contact's history (pypack_contact's mindlin_friction and sds_rolling), carried
  !> from list to list by pair identity. When all particles have one radius (alike),
  !> every pair has the same coefficients: they are held once, in k_alike and d_alike,
  !> and k and d hold no entry per pair. A scene without history holds no slip or roll.
  type :: pair_table
    real(dp), allocatable :: k(:)                    !< Hertz stiffness (4/3) E* sqrt(r*)
    real(dp), allocatable :: d(:)                    !< damping 2 xi sqrt(2 sqrt(r*) E* m*)
    real(dp), allocatable :: slip(:, :)              !< (nd, pairs) Mindlin history, else (nd, 0)
    real(dp), allocatable :: roll(:, :)              !< (nd, pairs) rolling history, else (nd, 0)
    logical :: alike = .false.
    real(dp) :: k_alike = 0.0_dp
    real(dp) :: d_alike = 0.0_dp
  end type pair_table

  !> The caller's progress callback, asked every check_every steps with the steps done;
  !> a non-zero answer ends the stage with status_interrupted. Through it the Python
  !> layer handles Ctrl-C within a fraction of a second during a long stage.
  abstract interface
    function progress_callback(steps) result(stop_now)
      import :: c_int
      integer(c_int), intent(in) :: steps
      integer(c_int) :: stop_now
    end function progress_callback
  end interface

  !> One thread's share of a stage (docs/architecture.md, "The time loop on threads").
  !> Between two list builds thread t owns the particles lo..hi (the moving ones; the last
  !> thread also owns the held ones up to n as scratch): it clears, sums and integrates
  !> their forces, runs their neighbour rows and their wall contacts. A row's partner j
  !> above last (owned by a later thread) is summed into the spill buffers instead, which
  !> the owner of j adds in thread order: no two threads write one force, forces agree
  !> with the serial ones to round-off, and a seed gives the same pack for the same
  !> thread count. The spill buffers span only the moving partners beyond last (in cell
  !> order a few planes of cells), not all particles; a held partner's reaction is not
  !> kept (held particles do not move).
  type :: thread_block
    integer :: lo = 1                          !< first particle (and row) it owns
    integer :: hi = 0                          !< last moving particle it owns
    integer :: last = 0                        !< last particle whose force it writes directly
    integer :: spill_hi = 0                    !< spill buffers span last+1..spill_hi
    real(dp), allocatable :: spill_f(:, :)     !< (nd, last+1:spill_hi)
    real(dp), allocatable :: spill_tq(:, :)    !< (ns, last+1:spill_hi) with rotations, else (ns, 0)
    integer, allocatable :: walls(:)           !< its moving particles near a wall
    integer, allocatable :: rows(:)            !< list-build scratch: its rows' partners
    integer :: count = 0                       !< partners in rows
    real(dp) :: overlap = 0.0_dp               !< largest delta / r of its contacts this step
    real(dp) :: drift = 0.0_dp                 !< largest squared move since the list build
    real(dp) :: total = 0.0_dp                 !< sum of squared moves (tests for NaN)
  end type thread_block

contains

  !> The stage's parameters from the arrays of the f2py settle (slots rp_*, ip_*); nw > 0:
  !> rotations on. Derived switches and E* are set here; the caller checks the ranges.
  pure function params_from_arrays(rpar, ipar, nw) result(p)
    real(dp), intent(in) :: rpar(n_real_params)
    integer, intent(in) :: ipar(n_int_params), nw
    type(settle_params) :: p
    real(dp) :: young, poisson, young_wall, poisson_wall

    young = rpar(rp_young)
    poisson = rpar(rp_poisson)
    young_wall = rpar(rp_young_wall)
    poisson_wall = rpar(rp_poisson_wall)
    p%box = rpar(rp_box:rp_box + 2)
    p%period = rpar(rp_period:rp_period + 2)
    p%periodic = any(p%period > 0.0_dp)
    p%cylinder_radius = rpar(rp_cylinder_radius)
    p%cylinder = p%cylinder_radius > 0.0_dp
    p%density = rpar(rp_density)
    p%estar = effective_modulus(young, poisson, young, poisson)
    p%estar_wall = effective_modulus(young, poisson, rpar(rp_young_wall), rpar(rp_poisson_wall))
    p%damping = rpar(rp_damping)
    p%friction = rpar(rp_friction)
    p%wall_friction = rpar(rp_wall_friction)
    p%gravity = rpar(rp_gravity)
    p%drag = rpar(rp_drag)
    p%vfluid = rpar(rp_vfluid:rp_vfluid + 2)
    p%alpha1 = rpar(rp_alpha1)
    p%beta1 = rpar(rp_beta1)
    p%alpha2 = rpar(rp_alpha2)
    p%beta2 = rpar(rp_beta2)
    p%cutoff = rpar(rp_cutoff)
    p%dt = rpar(rp_dt)
    p%skin = rpar(rp_skin)
    p%max_overlap = rpar(rp_max_overlap)
    p%ke_stop = rpar(rp_ke_stop)
    p%ke_stop_from = ipar(ip_ke_stop_from)
    p%n_held = ipar(ip_n_held)
    p%integrator = ipar(ip_integrator)
    p%nthreads = max(1, ipar(ip_nthreads))
    p%rotations = nw > 0
    p%use_friction = p%friction > 0.0_dp
    p%use_drag = abs(p%drag) > 0.0_dp
    p%use_nearfield = (abs(p%alpha1) > 0.0_dp .or. abs(p%alpha2) > 0.0_dp) &
                      .and. p%cutoff > 0.0_dp
    ! Tangential and rolling sub-models (docs/model.md, section 2): k_t = 8 G* a is held
    ! as 6 G* / E* times the Hertz k sqrt(delta), a = sqrt(delta r*).
    p%pair_law%tangential = merge(tangential_mindlin, tangential_sliding, &
                                  ipar(ip_tangential) == tangential_mindlin)
    p%pair_law%rolling = merge(rolling_sds, rolling_none, ipar(ip_rolling) == rolling_sds)
    p%pair_law%mu = p%friction
    p%pair_law%damping_t = rpar(rp_tangential_damping)
    p%pair_law%k_roll = rpar(rp_rolling_stiffness)
    p%pair_law%gamma_roll = rpar(rp_rolling_damping)
    p%pair_law%mu_roll = rpar(rp_rolling_friction)
    p%pair_law%dt = p%dt
    p%wall_law = p%pair_law
    p%wall_law%mu = p%wall_friction
    if (p%estar > 0.0_dp) p%pair_law%kt_ratio = 6.0_dp * effective_shear_modulus( &
      young, poisson, young, poisson) / p%estar
    if (p%estar_wall > 0.0_dp) p%wall_law%kt_ratio = 6.0_dp * effective_shear_modulus( &
      young, poisson, young_wall, poisson_wall) / p%estar_wall
    p%use_rolling = p%pair_law%rolling == rolling_sds .and. p%rotations
    p%history = p%pair_law%tangential == tangential_mindlin .or. p%use_rolling
    if (.not. p%use_rolling) then
      p%pair_law%rolling = rolling_none
      p%wall_law%rolling = rolling_none
    end if
  end function params_from_arrays
end module pypack_params
