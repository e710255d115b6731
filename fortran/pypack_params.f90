!> The scalars of one settling stage, gathered once by the API layer.
!> Feature switches (rotations, friction, drag, near-field) are fixed here, outside the
!> step loop, so that each scene pays only for the physics it has (docs/model.md, section 3).
module pypack_params
  use, intrinsic :: iso_c_binding, only: c_int
  use pypack_kinds, only: dp
  implicit none (type, external)
  private
  public :: settle_params, thread_forces, progress_callback, integrator_algorithm2, integrator_forward_euler, tiny_slip

  integer, parameter :: integrator_algorithm2 = 0      !< paper's Algorithm 2: x(t+dt) = x(t) + dt v(t+dt)
  integer, parameter :: integrator_forward_euler = 1   !< eq. 21 read literally: x(t+dt) = x(t) + dt v(t)
  !> Sliding speeds below this (m/s) have no direction: no friction force (docs/model.md, section 2).
  real(dp), parameter :: tiny_slip = 1.0e-12_dp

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
  end type settle_params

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

  !> Per-thread force and moment buffers of the parallel pair loop, combined in a fixed
  !> thread order so that a seed gives the same pack for a given thread count (an OpenMP
  !> reduction combines the threads' sums in whatever order they finish).
  type :: thread_forces
    real(dp), allocatable :: f(:, :, :)        !< (nd, n, threads)
    real(dp), allocatable :: tq(:, :, :)       !< (ns, n or 0, threads)
    real(dp), allocatable :: overlap(:)        !< (threads) largest delta / r of the step
  end type thread_forces
end module pypack_params
