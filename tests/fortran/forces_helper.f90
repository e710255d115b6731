!> What the force tests share: a stage's settle_params made from named values the way
!> settle makes them (the slots of pypack_params, then params_from_arrays, so the derived
!> switches agree with the values), the forces and moments of a scene through
!> compute_forces (neighbour list, law coefficients and contact states built as settle
!> builds them), so that no test spells out compute_forces' arguments, and the check
!> that counts failures.
module forces_helper
  use pypack_kinds, only: dp, pi
  use pypack_params, only: settle_params, pair_table, params_from_arrays, &
                           rp_box, rp_period, rp_cylinder_radius, rp_density, rp_young, &
                           rp_poisson, rp_young_wall, rp_poisson_wall, rp_damping, rp_friction, &
                           rp_wall_friction, rp_dt, rp_skin, rp_max_overlap, n_real_params, &
                           ip_nthreads, n_int_params
  use pypack_cells, only: cell_grid, neighbour_list, grid_build, neighbour_list_build
  use pypack_integrate_3d, only: compute_forces_3d => compute_forces, &
                                 pair_coefficients_3d => pair_coefficients
  use pypack_integrate_2d, only: compute_forces_2d => compute_forces, &
                                 pair_coefficients_2d => pair_coefficients
  implicit none (type, external)
  private
  public :: scene_params, forces, expect, failures

  integer :: failures = 0          !< checks failed so far

contains

  !> The parameters of a test scene: the tests' material (E = 1e8 Pa, nu = 0.25 for the
  !> particles and the walls, rho = 1000 kg/m^3, xi = 0.1, mu_d = 0.2 between particles
  !> and against the walls), skin 1 mm, no gravity, rotations on, in a 1 m x 1 m box;
  !> the optional arguments, by name, replace the container, the friction or the rotations.
  function scene_params(box, period, cylinder_radius, friction, rotations) result(p)
    real(dp), intent(in), optional :: box(3), period(3), cylinder_radius, friction
    logical, intent(in), optional :: rotations
    type(settle_params) :: p
    real(dp) :: rpar(n_real_params)
    integer :: ipar(n_int_params), nw

    rpar = 0.0_dp
    ipar = 0
    rpar(rp_box:rp_box + 2) = [1.0_dp, 1.0_dp, 0.0_dp]
    if (present(box)) rpar(rp_box:rp_box + 2) = box
    if (present(period)) rpar(rp_period:rp_period + 2) = period
    if (present(cylinder_radius)) rpar(rp_cylinder_radius) = cylinder_radius
    rpar(rp_density) = 1000.0_dp
    rpar(rp_young) = 1.0e8_dp
    rpar(rp_poisson) = 0.25_dp
    rpar(rp_young_wall) = 1.0e8_dp
    rpar(rp_poisson_wall) = 0.25_dp
    rpar(rp_damping) = 0.1_dp
    rpar(rp_friction) = 0.2_dp
    if (present(friction)) rpar(rp_friction) = friction
    rpar(rp_wall_friction) = rpar(rp_friction)
    rpar(rp_dt) = 1.0e-6_dp
    rpar(rp_skin) = 0.001_dp
    rpar(rp_max_overlap) = 0.1_dp
    ipar(ip_nthreads) = 1
    nw = 1                          ! rotations on: spins stored
    if (present(rotations)) then
      if (.not. rotations) nw = 0
    end if
    p = params_from_arrays(rpar, ipar, nw)
  end function scene_params

  !> Forces fs and moments ts on the particles of a scene (all of them moving and
  !> checked against the walls), and the step's largest overlap ratio; 2D or 3D by the
  !> rows of xs (one spin component in 2D, three in 3D).
  subroutine forces(q, xs, vs, ws, rs, fs, ts, overlap)
    type(settle_params), intent(in) :: q
    real(dp), intent(in) :: xs(:, :), vs(:, :), ws(:, :), rs(:)
    real(dp), intent(out) :: fs(:, :), ts(:, :), overlap
    type(cell_grid) :: g
    type(neighbour_list) :: l
    type(pair_table) :: pairs
    real(dp) :: ms(size(rs))
    integer :: n, k
    n = size(rs)
    ms = q%density * 4.0_dp / 3.0_dp * pi * rs**3
    if (.not. listed(q, xs, rs, g, l)) then
      fs = 0.0_dp
      ts = 0.0_dp
      overlap = 0.0_dp
      return
    end if
    if (size(xs, 1) == 3) then
      call pair_coefficients_3d(q, n, rs, ms, l, pairs)
      call compute_forces_3d(q, n, n, xs, vs, ws, rs, ms, 1.0_dp / rs, l, pairs, &
                             [(k, k = 1, n)], fs, ts, overlap)
    else
      call pair_coefficients_2d(q, n, rs, ms, l, pairs)
      call compute_forces_2d(q, n, n, xs, vs, ws, rs, ms, 1.0_dp / rs, l, pairs, &
                             [(k, k = 1, n)], fs, ts, overlap)
    end if
  end subroutine forces

  !> The neighbour list of a scene with its periods, as settle builds it; .false. (and a
  !> failure counted) when the grid refuses the scene.
  logical function listed(q, xs, rs, g, l)
    type(settle_params), intent(in) :: q
    real(dp), intent(in) :: xs(:, :), rs(:)
    type(cell_grid), intent(inout) :: g
    type(neighbour_list), intent(inout) :: l
    integer :: stat
    call grid_build(g, xs, 2.0_dp * maxval(rs) + q%skin, stat, q%period)
    listed = stat == 0
    if (.not. listed) then
      failures = failures + 1
      print '(a, i0, a)', 'forces: grid_build refused the scene (status ', stat, ')'
      return
    end if
    call neighbour_list_build(l, g, xs, rs, 0.0_dp, q%skin)
  end function listed

  !> Count a failure, and say what failed, unless |got - want| <= rtol |want| (a NaN fails).
  subroutine expect(what, got, want, rtol)
    character(*), intent(in) :: what
    real(dp), intent(in) :: got, want, rtol
    if (.not. abs(got - want) <= rtol * abs(want)) then
      failures = failures + 1
      print '(a, a, es24.16, a, es24.16)', what, ': got ', got, ' want ', want
    end if
  end subroutine expect
end module forces_helper
