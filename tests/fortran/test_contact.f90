!> One pair force and one wall force (with friction and its moment) against values
!> computed by hand from the contact law of docs/model.md, section 2 (E = 1e8 Pa, nu = 0.25, rho = 1000 kg/m^3,
!> r = 0.01 m, xi = 0.1, mu = 0.2). Then the periodic and cylindrical containers: pairs
!> touching across the seam (3D along x, across the corner of x and y, and 2D) against
!> the closed-form Hertz force and against the same pair away from the seam; the
!> curved wall of a cylinder (elastic, damped, friction and its moment) against hand
!> values, with no force from the box planes; no side wall along a periodic axis.
program test_contact
  use pypack_kinds, only: dp
  use pypack_params, only: settle_params
  use forces_helper, only: scene_params, forces, expect, failures
  implicit none (type, external)
  type(settle_params) :: p
  real(dp) :: x(3, 2), v(3, 2), w(3, 2), r(2), f(3, 2), tq(3, 2), ovl
  real(dp) :: xw(3, 1), vw(3, 1), ww(3, 1), rw(1), fw(3, 1), tw(3, 1)

  p = scene_params()                    ! the tests' material, 1 m x 1 m box, no gravity
  call expect('E* = E / (2 (1 - nu^2))', p%estar, 5.333333333333333e7_dp, 1.0e-14_dp)

  ! Pair: overlap 1e-4 m along x, approaching at 0.5 m/s.
  r = 0.01_dp
  x(:, 1) = [0.5_dp, 0.5_dp, 0.5_dp]
  x(:, 2) = x(:, 1) + [0.02_dp - 1.0e-4_dp, 0.0_dp, 0.0_dp]
  v(:, 1) = [0.25_dp, 0.0_dp, 0.0_dp]
  v(:, 2) = [-0.25_dp, 0.0_dp, 0.0_dp]
  w = 0.0_dp
  call forces(p, x, v, w, r, f, tq, ovl)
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
  call forces(p, x, v, w, r, f, tq, ovl)
  call expect('pair friction on i', f(2, 1), 0.2_dp * 5.028314888437672_dp, 1.0e-12_dp)
  call expect('pair friction on j', f(2, 2), -0.2_dp * 5.028314888437672_dp, 1.0e-12_dp)
  call expect('pair friction moment on i', tq(3, 1), 0.01_dp * 0.2_dp * 5.028314888437672_dp, &
              1.0e-12_dp)
  call expect('pair friction moment on j', tq(3, 2), 0.01_dp * 0.2_dp * 5.028314888437672_dp, &
              1.0e-12_dp)
  ! Spin w_z = 10 rad/s on i moves its contact point at w r = 0.1 m/s along +y, with j:
  ! no sliding, no friction (contact-point velocities, paper eq. 14 corrected).
  w(3, 1) = 10.0_dp
  call forces(p, x, v, w, r, f, tq, ovl)
  call expect('rolling contact: no friction', abs(f(2, 1)), 0.0_dp, 0.0_dp)
  w = 0.0_dp

  ! Wall: a particle 2e-5 m into the floor, falling at 0.3 m/s and sliding at 1 m/s.
  rw = 0.01_dp
  xw(:, 1) = [0.5_dp, 0.5_dp, 0.01_dp - 2.0e-5_dp]
  vw(:, 1) = [1.0_dp, 0.0_dp, -0.3_dp]
  ww = 0.0_dp
  call forces(p, xw, vw, ww, rw, fw, tw, ovl)
  ! hand: (4/3) E* sqrt(0.01) (2e-5)^1.5 = 0.636037 N; d* = 2.82713 N s/m; F = 0.636037 + 0.3 d*
  call expect('wall normal force', fw(3, 1), 1.4841768594311155_dp, 1.0e-12_dp)
  call expect('wall friction -mu F_n', fw(1, 1), -0.2_dp * 1.4841768594311155_dp, 1.0e-12_dp)
  call expect('wall friction moment r mu F_n', tw(2, 1), 0.01_dp * 0.2_dp * 1.4841768594311155_dp, &
              1.0e-12_dp)

  call check_seam_3d()
  call check_seam_corner()
  call check_seam_2d()
  call check_cylinder()
  call check_periodic_walls()

  if (failures > 0) then
    print '(a, i0, a)', 'test_contact: ', failures, ' failures'
    error stop 1
  end if
  print '(a)', 'test_contact: pair, wall, seam and cylinder forces equal the hand-computed values'

contains

  !> Two spheres (r = 0.01 m) across the seam of a periodic x (L = 0.1 m): x = 0.005 and
  !> x = L - 0.013, so the minimum image is 0.018 m, delta = 0.002 m. At rest the force is
  !> (4/3) E* sqrt(0.005) 0.002^1.5 = 449.746156112836 N (mpmath), pushing sphere 1 along
  !> +x (its partner lies at -x across the seam). Then, moving and spinning, the pair
  !> must feel what the same pair feels when shifted by L/2 away from the seam.
  subroutine check_seam_3d()
    type(settle_params) :: q
    real(dp) :: xs(3, 2), vs(3, 2), ws(3, 2), rs(2), fs(3, 2), ts(3, 2), f2(3, 2), t2(3, 2), &
                overlap, shift
    integer :: k
    real(dp), parameter :: fhertz = 449.746156112836171662_dp
    q = scene_params(box=[0.1_dp, 1.0_dp, 0.0_dp], period=[0.1_dp, 0.0_dp, 0.0_dp])
    rs = 0.01_dp
    xs(:, 1) = [0.005_dp, 0.5_dp, 0.5_dp]
    xs(:, 2) = [0.1_dp - 0.013_dp, 0.5_dp, 0.5_dp]
    vs = 0.0_dp
    ws = 0.0_dp
    call forces(q, xs, vs, ws, rs, fs, ts, overlap)
    call expect('seam 3D: Hertz force on 1 along +x', fs(1, 1), fhertz, 1.0e-12_dp)
    call expect('seam 3D: Hertz force on 2 along -x', fs(1, 2), -fhertz, 1.0e-12_dp)
    call expect('seam 3D: no y, z force', maxval(abs(fs(2:3, :))), 0.0_dp, 0.0_dp)
    call expect('seam 3D: no moment at rest', maxval(abs(ts)), 0.0_dp, 0.0_dp)
    call expect('seam 3D: overlap ratio', overlap, 0.2_dp, 1.0e-12_dp)

    ! Approaching, sliding and spinning: damping, friction and moments at the seam.
    vs(:, 1) = [-0.2_dp, 0.05_dp, 0.1_dp]
    vs(:, 2) = [0.1_dp, -0.1_dp, 0.0_dp]
    ws(:, 1) = [1.0_dp, -2.0_dp, 3.0_dp]
    ws(:, 2) = [-0.5_dp, 0.0_dp, 4.0_dp]
    call forces(q, xs, vs, ws, rs, fs, ts, overlap)
    shift = 0.05_dp
    call forces(q, xs + reshape([shift, 0.0_dp, 0.0_dp, shift, 0.0_dp, 0.0_dp], [3, 2]) &
                   - reshape([0.0_dp, 0.0_dp, 0.0_dp, 0.1_dp, 0.0_dp, 0.0_dp], [3, 2]), &
                   vs, ws, rs, f2, t2, overlap)
    do k = 1, 3
      call expect('seam 3D moving: force on 1 as away from the seam', fs(k, 1), f2(k, 1), 1.0e-11_dp)
      call expect('seam 3D moving: force on 2 as away from the seam', fs(k, 2), f2(k, 2), 1.0e-11_dp)
      call expect('seam 3D moving: moment on 1 as away from the seam', ts(k, 1), t2(k, 1), 1.0e-11_dp)
      call expect('seam 3D moving: moment on 2 as away from the seam', ts(k, 2), t2(k, 2), 1.0e-11_dp)
    end do
    if (abs(fs(1, 1)) <= fhertz .or. maxval(abs(ts)) == 0.0_dp) then
      failures = failures + 1
      print '(a)', 'seam 3D moving: no damping or no friction moment'
    end if
  end subroutine check_seam_3d

  !> Across the corner of a periodic x and y (L = 0.1, B = 0.12): sphere 2 lies at
  !> (-0.0108, -0.0144) from sphere 1 in the minimum image, distance 0.018, the same
  !> delta and force as above, along (0.6, 0.8) on sphere 1.
  subroutine check_seam_corner()
    type(settle_params) :: q
    real(dp) :: xs(3, 2), vs(3, 2), ws(3, 2), rs(2), fs(3, 2), ts(3, 2), overlap
    real(dp), parameter :: fhertz = 449.746156112836171662_dp
    q = scene_params(box=[0.1_dp, 0.12_dp, 0.0_dp], period=[0.1_dp, 0.12_dp, 0.0_dp])
    rs = 0.01_dp
    xs(:, 1) = [0.005_dp, 0.006_dp, 0.3_dp]
    xs(:, 2) = [0.1_dp + 0.005_dp - 0.0108_dp, 0.12_dp + 0.006_dp - 0.0144_dp, 0.3_dp]
    vs = 0.0_dp
    ws = 0.0_dp
    call forces(q, xs, vs, ws, rs, fs, ts, overlap)
    call expect('corner seam: force on 1 along x', fs(1, 1), 0.6_dp * fhertz, 1.0e-11_dp)
    call expect('corner seam: force on 1 along y', fs(2, 1), 0.8_dp * fhertz, 1.0e-11_dp)
    call expect('corner seam: force on 2 along x', fs(1, 2), -0.6_dp * fhertz, 1.0e-11_dp)
    call expect('corner seam: force on 2 along y', fs(2, 2), -0.8_dp * fhertz, 1.0e-11_dp)
    call expect('corner seam: no z force', maxval(abs(fs(3, :))), 0.0_dp, 0.0_dp)
  end subroutine check_seam_corner

  !> Two discs across the seam of a periodic x in 2D, the same numbers as in 3D.
  subroutine check_seam_2d()
    type(settle_params) :: q
    real(dp) :: xs(2, 2), vs(2, 2), ws(1, 2), rs(2), fs(2, 2), ts(1, 2), overlap
    real(dp), parameter :: fhertz = 449.746156112836171662_dp
    q = scene_params(box=[0.1_dp, 0.0_dp, 0.0_dp], period=[0.1_dp, 0.0_dp, 0.0_dp])
    rs = 0.01_dp
    xs(:, 1) = [0.1_dp - 0.013_dp, 0.5_dp]
    xs(:, 2) = [0.005_dp, 0.5_dp]
    vs = 0.0_dp
    ws = 0.0_dp
    call forces(q, xs, vs, ws, rs, fs, ts, overlap)
    call expect('seam 2D: force on 1 along -x', fs(1, 1), -fhertz, 1.0e-12_dp)
    call expect('seam 2D: force on 2 along +x', fs(1, 2), fhertz, 1.0e-12_dp)
    call expect('seam 2D: no y force', maxval(abs(fs(2, :))), 0.0_dp, 0.0_dp)
  end subroutine check_seam_2d

  !> Cylinder R = 0.1 m; box planes at x = 0, 0.06 and y = 0, 0.06 that must play no part.
  !> Sphere 1 at radial direction (-0.6, 0.8), rho = R - r + 2e-5 (x < r and y > B - r:
  !> both box planes would push it); sphere 2 along (0.28, 0.96), rho = R - r + 5e-5, also
  !> 1e-5 into the floor; sphere 3 inside, clear of the wall; sphere 4 on the axis.
  !> Hand values (mpmath): F(2e-5) = 0.636037113599940 N, F(5e-5) = 2.51415744421884 N,
  !> floor F(1e-5) = 0.224873078056418 N; d*(2e-5) = 2.82713248610392 N s/m.
  subroutine check_cylinder()
    type(settle_params) :: q
    real(dp) :: xs(3, 4), vs(3, 4), ws(3, 4), rs(4), fs(3, 4), ts(3, 4), overlap
    real(dp), parameter :: f1 = 0.636037113599940180_dp, f2 = 2.51415744421883564_dp, &
                           ffloor = 0.224873078056418086_dp, d1 = 2.82713248610391716_dp
    q = scene_params(box=[0.06_dp, 0.06_dp, 0.0_dp], cylinder_radius=0.1_dp)
    rs = 0.01_dp
    xs(:, 1) = [-0.6_dp * 0.09002_dp, 0.8_dp * 0.09002_dp, 0.5_dp]
    xs(:, 2) = [0.28_dp * 0.09005_dp, 0.96_dp * 0.09005_dp, 0.01_dp - 1.0e-5_dp]
    xs(:, 3) = [0.02_dp, -0.03_dp, 0.5_dp]
    xs(:, 4) = [0.0_dp, 0.0_dp, 0.3_dp]
    vs = 0.0_dp
    ws = 0.0_dp
    call forces(q, xs, vs, ws, rs, fs, ts, overlap)
    ! Force along -radial: (0.6, -0.8) F on sphere 1, (-0.28, -0.96) F on sphere 2.
    call expect('cylinder: sphere 1 force x', fs(1, 1), 0.6_dp * f1, 1.0e-9_dp)
    call expect('cylinder: sphere 1 force y', fs(2, 1), -0.8_dp * f1, 1.0e-9_dp)
    call expect('cylinder: sphere 1 no z force', fs(3, 1), 0.0_dp, 0.0_dp)
    call expect('cylinder: sphere 2 force x', fs(1, 2), -0.28_dp * f2, 1.0e-9_dp)
    call expect('cylinder: sphere 2 force y', fs(2, 2), -0.96_dp * f2, 1.0e-9_dp)
    call expect('cylinder: sphere 2 floor force', fs(3, 2), ffloor, 1.0e-9_dp)
    call expect('cylinder: sphere 3 clear of the wall', maxval(abs(fs(:, 3))), 0.0_dp, 0.0_dp)
    call expect('cylinder: sphere 4 on the axis', maxval(abs(fs(:, 4))), 0.0_dp, 0.0_dp)
    call expect('cylinder: no moments at rest', maxval(abs(ts)), 0.0_dp, 0.0_dp)
    call expect('cylinder: overlap ratio', overlap, 5.0e-3_dp, 1.0e-9_dp)

    ! Sphere 1 moving into the wall at 0.3 m/s: F_n = F(2e-5) + 0.3 d* along -radial.
    vs(:, 1) = 0.3_dp * [-0.6_dp, 0.8_dp, 0.0_dp]
    call forces(q, xs, vs, ws, rs, fs, ts, overlap)
    call expect('cylinder damped: force x', fs(1, 1), 0.6_dp * (f1 + 0.3_dp * d1), 1.0e-9_dp)
    call expect('cylinder damped: force y', fs(2, 1), -0.8_dp * (f1 + 0.3_dp * d1), 1.0e-9_dp)

    ! Sphere 1 sliding along the wall at 0.2 m/s along t = z x n = (-0.8, -0.6, 0):
    ! F_n = F(2e-5) radial; friction mu F_n along -t = (0.8, 0.6, 0); moment
    ! r n x (mu F_n (-t)) = -r mu F_n z.
    vs(:, 1) = 0.2_dp * [-0.8_dp, -0.6_dp, 0.0_dp]
    call forces(q, xs, vs, ws, rs, fs, ts, overlap)
    call expect('cylinder friction: force x', fs(1, 1), 0.6_dp * f1 + 0.8_dp * 0.2_dp * f1, 1.0e-9_dp)
    call expect('cylinder friction: force y', fs(2, 1), -0.8_dp * f1 + 0.6_dp * 0.2_dp * f1, 1.0e-9_dp)
    call expect('cylinder friction: moment z', ts(3, 1), -0.01_dp * 0.2_dp * f1, 1.0e-9_dp)
    call expect('cylinder friction: moment x, y', maxval(abs(ts(1:2, 1))), 0.0_dp, 1.0e-12_dp)
  end subroutine check_cylinder

  !> No side wall along a periodic axis: spheres (r = 0.01) at x = 0.004 and x = L - 0.004
  !> with x periodic, and at y = 0.003 with y periodic, feel nothing; the floor still acts.
  !> Positive control: the same spheres with the axis open feel the wall,
  !> (4/3) E* sqrt(0.01) 0.006^1.5 = 3304.94578876366 N.
  subroutine check_periodic_walls()
    type(settle_params) :: q
    real(dp) :: xs(3, 3), vs(3, 3), ws(3, 3), rs(3), fs(3, 3), ts(3, 3), overlap
    real(dp) :: x2(2, 2), v2(2, 2), w2(1, 2), r2(2), f2(2, 2), t2(1, 2)
    real(dp), parameter :: fwall = 3304.94578876366240869_dp, ffloor = 0.224873078056418086_dp
    q = scene_params(period=[1.0_dp, 0.0_dp, 0.0_dp])
    rs = 0.01_dp
    xs(:, 1) = [0.004_dp, 0.5_dp, 0.5_dp]
    xs(:, 2) = [1.0_dp - 0.004_dp, 0.3_dp, 0.5_dp]
    xs(:, 3) = [0.002_dp, 0.7_dp, 0.01_dp - 1.0e-5_dp]
    vs = 0.0_dp
    vs(1, :) = -0.5_dp                  ! moving towards where the wall x = 0 would be
    ws = 0.0_dp
    call forces(q, xs, vs, ws, rs, fs, ts, overlap)
    call expect('periodic x: no wall force at x < r', maxval(abs(fs(:, 1))), 0.0_dp, 0.0_dp)
    call expect('periodic x: no wall force at x > L - r', maxval(abs(fs(:, 2))), 0.0_dp, 0.0_dp)
    call expect('periodic x: floor normal force', fs(3, 3), ffloor, 1.0e-9_dp)
    call expect('periodic x: floor friction only, along +x', fs(1, 3), 0.2_dp * ffloor, 1.0e-9_dp)
    call expect('periodic x: nothing along y', maxval(abs(fs(2, :))), 0.0_dp, 0.0_dp)
    q = scene_params()
    vs = 0.0_dp
    call forces(q, xs, vs, ws, rs, fs, ts, overlap)
    call expect('open x: wall x = 0 pushes', fs(1, 1), fwall, 1.0e-9_dp)
    call expect('open x: wall x = L pushes', fs(1, 2), -fwall, 1.0e-9_dp)

    ! y periodic only (x walls stay): a sphere at y = 0.003 feels nothing.
    q = scene_params(period=[0.0_dp, 1.0_dp, 0.0_dp])
    xs(:, 1) = [0.5_dp, 0.003_dp, 0.5_dp]
    xs(:, 2) = [0.5_dp, 0.999_dp, 0.3_dp]
    xs(:, 3) = [0.004_dp, 0.5_dp, 0.5_dp]
    call forces(q, xs, vs, ws, rs, fs, ts, overlap)
    call expect('periodic y: no wall force at y < r', maxval(abs(fs(:, 1))), 0.0_dp, 0.0_dp)
    call expect('periodic y: no wall force at y > B - r', maxval(abs(fs(:, 2))), 0.0_dp, 0.0_dp)
    call expect('periodic y: open x wall still pushes', fs(1, 3), fwall, 1.0e-9_dp)

    ! 2D, x periodic: a disc at x = 0.004 feels nothing.
    q = scene_params(box=[1.0_dp, 0.0_dp, 0.0_dp], period=[1.0_dp, 0.0_dp, 0.0_dp])
    r2 = 0.01_dp
    x2(:, 1) = [0.004_dp, 0.5_dp]
    x2(:, 2) = [0.999_dp, 0.2_dp]
    v2 = 0.0_dp
    w2 = 0.0_dp
    call forces(q, x2, v2, w2, r2, f2, t2, overlap)
    call expect('2D periodic x: no wall force', maxval(abs(f2)), 0.0_dp, 0.0_dp)
  end subroutine check_periodic_walls
end program test_contact
