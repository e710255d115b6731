!> One pair force and one wall force (with friction and its moment) against values
!> computed by hand from the contact law of docs/model.md, section 2 (E = 1e8 Pa, nu = 0.25, rho = 1000 kg/m^3,
!> r = 0.01 m, xi = 0.1, mu = 0.2).
program test_contact
  use pypack_kinds, only: dp, pi
  use pypack_params, only: settle_params, thread_forces
  use pypack_contact, only: effective_modulus
  use pypack_cells, only: cell_grid, neighbour_list, grid_build, neighbour_list_build
  use pypack_integrate_3d, only: compute_forces, pair_coefficients
  implicit none (type, external)
  type(settle_params) :: p
  type(thread_forces) :: work
  type(cell_grid) :: grid
  type(neighbour_list) :: nl
  real(dp) :: x(3, 2), v(3, 2), w(3, 2), r(2), mass(2), f(3, 2), tq(3, 2), ovl
  real(dp), allocatable :: pair_k(:), pair_d(:)
  real(dp) :: xw(3, 1), vw(3, 1), ww(3, 1), rw(1), mw(1), fw(3, 1), tw(3, 1)
  integer :: failures, status

  failures = 0
  p%box = [1.0_dp, 1.0_dp, 0.0_dp]
  p%density = 1000.0_dp
  p%estar = effective_modulus(1.0e8_dp, 0.25_dp, 1.0e8_dp, 0.25_dp)
  p%estar_wall = p%estar
  p%damping = 0.1_dp
  p%friction = 0.2_dp
  p%wall_friction = 0.2_dp
  p%gravity = 0.0_dp
  p%skin = 0.001_dp
  p%rotations = .true.
  p%use_friction = .true.
  call expect('E* = E / (2 (1 - nu^2))', p%estar, 5.333333333333333e7_dp, 1.0e-14_dp)

  ! Pair: overlap 1e-4 m along x, approaching at 0.5 m/s.
  r = 0.01_dp
  mass = p%density * 4.0_dp / 3.0_dp * pi * r**3
  x(:, 1) = [0.5_dp, 0.5_dp, 0.5_dp]
  x(:, 2) = x(:, 1) + [0.02_dp - 1.0e-4_dp, 0.0_dp, 0.0_dp]
  v(:, 1) = [0.25_dp, 0.0_dp, 0.0_dp]
  v(:, 2) = [-0.25_dp, 0.0_dp, 0.0_dp]
  w = 0.0_dp
  call grid_build(grid, x, 0.021_dp, status)
  call neighbour_list_build(nl, grid, x, r, 0.0_dp, p%skin)
  call pair_coefficients(p, 2, r, mass, nl, pair_k, pair_d)
  call compute_forces(p, 2, x, v, w, r, mass, 1.0_dp / r, nl, pair_k, pair_d, f, tq, ovl, work)
  ! hand: (4/3) E* sqrt(0.005) (1e-4)^1.5 = 5.02831 N; d* = 2.51372 N s/m; F = 5.02831 + 0.5 d*
  call expect('pair normal force on i', f(1, 1), -6.285172760810359_dp, 1.0e-12_dp)
  call expect('pair force on j (third law)', f(1, 2), 6.285172760810359_dp, 1.0e-12_dp)
  call expect('pair overlap ratio', ovl, 1.0e-2_dp, 1.0e-9_dp)
  call expect('head-on: no friction moment', maxval(abs(tq)), 0.0_dp, 0.0_dp)

  ! Pair friction: same overlap, no normal motion, j sliding along +y at 0.1 m/s.
  ! hand: F_n = 5.02831 N (elastic only); F_t = mu F_n = 1.00566 N along +y on i, -y on j;
  ! moments r (n x F_t) = 0.01 * 1.00566 N m about +z on both spheres.
  v = 0.0_dp
  v(2, 2) = 0.1_dp
  call compute_forces(p, 2, x, v, w, r, mass, 1.0_dp / r, nl, pair_k, pair_d, f, tq, ovl, work)
  call expect('pair friction on i', f(2, 1), 0.2_dp * 5.028314888437672_dp, 1.0e-12_dp)
  call expect('pair friction on j', f(2, 2), -0.2_dp * 5.028314888437672_dp, 1.0e-12_dp)
  call expect('pair friction moment on i', tq(3, 1), 0.01_dp * 0.2_dp * 5.028314888437672_dp, &
              1.0e-12_dp)
  call expect('pair friction moment on j', tq(3, 2), 0.01_dp * 0.2_dp * 5.028314888437672_dp, &
              1.0e-12_dp)
  ! Spin w_z = 10 rad/s on i moves its contact point at w r = 0.1 m/s along +y, with j:
  ! no sliding, no friction (contact-point velocities, paper eq. 14 corrected).
  w(3, 1) = 10.0_dp
  call compute_forces(p, 2, x, v, w, r, mass, 1.0_dp / r, nl, pair_k, pair_d, f, tq, ovl, work)
  call expect('rolling contact: no friction', abs(f(2, 1)), 0.0_dp, 0.0_dp)
  w = 0.0_dp

  ! Wall: a particle 2e-5 m into the floor, falling at 0.3 m/s and sliding at 1 m/s.
  rw = 0.01_dp
  mw = mass(1)
  xw(:, 1) = [0.5_dp, 0.5_dp, 0.01_dp - 2.0e-5_dp]
  vw(:, 1) = [1.0_dp, 0.0_dp, -0.3_dp]
  ww = 0.0_dp
  call grid_build(grid, xw, 0.021_dp, status)
  call neighbour_list_build(nl, grid, xw, rw, 0.0_dp, p%skin)
  call pair_coefficients(p, 1, rw, mw, nl, pair_k, pair_d)
  call compute_forces(p, 1, xw, vw, ww, rw, mw, 1.0_dp / rw, nl, pair_k, pair_d, fw, tw, ovl, work)
  ! hand: (4/3) E* sqrt(0.01) (2e-5)^1.5 = 0.636037 N; d* = 2.82713 N s/m; F = 0.636037 + 0.3 d*
  call expect('wall normal force', fw(3, 1), 1.4841768594311155_dp, 1.0e-12_dp)
  call expect('wall friction -mu F_n', fw(1, 1), -0.2_dp * 1.4841768594311155_dp, 1.0e-12_dp)
  call expect('wall friction moment r mu F_n', tw(2, 1), 0.01_dp * 0.2_dp * 1.4841768594311155_dp, &
              1.0e-12_dp)

  if (failures > 0) then
    print '(a, i0, a)', 'test_contact: ', failures, ' failures'
    error stop 1
  end if
  print '(a)', 'test_contact: pair and wall forces equal the hand-computed values'

contains

  subroutine expect(what, got, want, rtol)
    character(*), intent(in) :: what
    real(dp), intent(in) :: got, want, rtol
    if (abs(got - want) > rtol * abs(want)) then
      failures = failures + 1
      print '(a, a, es24.16, a, es24.16)', what, ': got ', got, ' want ', want
    end if
  end subroutine expect
end program test_contact
