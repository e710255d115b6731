!> RSA of one layer: no overlap (brute force over all pairs, old particles included),
!> every particle inside the slab and the walls, the target volume reached, the same
!> layer from the same state, and the saturation status past RSA's reach. Then the
!> periodic and cylindrical containers (periodic 3D and 2D layers, down to periods of one
!> and two grid cells; a cylinder layer), checked by a brute force over the images
!> -1..1 of every pair, and rsa_place (given radii, largest first) up to and past
!> saturation, each reproducible from the same state.
program test_rsa
  use, intrinsic :: iso_fortran_env, only: int64
  use pypack_kinds, only: dp, pi, status_ok, status_rsa_saturated
  use pypack_rsa, only: rsa_layer, rsa_place, law_congruent, law_gaussian
  implicit none (type, external)
  integer, parameter :: capacity = 4000
  real(dp) :: x_old(3, 2), r_old(2), x(3, capacity), r(capacity), x2(3, capacity), r2(capacity)
  real(dp) :: box(2), volume
  integer(int64) :: state(6), start(6), tries
  integer :: n, n2, status, i, j, failures

  failures = 0
  box = [0.5_dp, 0.4_dp]
  ! Two old spheres poking into the slab [0.1, 0.25] from below.
  x_old(:, 1) = [0.2_dp, 0.2_dp, 0.09_dp]
  x_old(:, 2) = [0.3_dp, 0.1_dp, 0.10_dp]
  r_old = 0.03_dp
  start = [12345_int64, 67890_int64, 13579_int64, 24680_int64, 11111_int64, 22222_int64]
  state = start
  call rsa_layer(x_old, r_old, box, [0.0_dp, 0.0_dp], 0.0_dp, 0.1_dp, 0.25_dp, 0.25_dp * 0.5_dp * 0.4_dp * 0.15_dp, &
                 law_gaussian, 0.0_dp, 0.012_dp, 0.003_dp, 0.006_dp, 0.02_dp, .false., state, &
                 100000, x, r, n, tries, status)
  if (status /= status_ok .or. n < 10) call fail('layer not placed')
  volume = sum(4.0_dp / 3.0_dp * pi * r(1:n)**3)
  if (volume < 0.25_dp * 0.5_dp * 0.4_dp * 0.15_dp) call fail('target volume not reached')
  do i = 1, n
    if (r(i) < 0.006_dp .or. r(i) > 0.02_dp) call fail('radius outside [min, max]')
    if (any(x(1:2, i) - r(i) < 0.0_dp) .or. any(x(1:2, i) + r(i) > box)) call fail('outside a wall')
    if (x(3, i) - r(i) < 0.1_dp .or. x(3, i) + r(i) > 0.25_dp) call fail('outside the slab')
    do j = 1, 2
      if (sum((x(:, i) - x_old(:, j))**2) < (r(i) + r_old(j))**2) call fail('overlaps an old one')
    end do
    do j = i + 1, n
      if (sum((x(:, i) - x(:, j))**2) < (r(i) + r(j))**2) call fail('overlap in the layer')
    end do
  end do
  state = start
  call rsa_layer(x_old, r_old, box, [0.0_dp, 0.0_dp], 0.0_dp, 0.1_dp, 0.25_dp, 0.25_dp * 0.5_dp * 0.4_dp * 0.15_dp, &
                 law_gaussian, 0.0_dp, 0.012_dp, 0.003_dp, 0.006_dp, 0.02_dp, .false., state, &
                 100000, x2, r2, n2, tries, status)
  if (n2 /= n .or. any(x2(:, 1:n) /= x(:, 1:n)) .or. any(r2(1:n) /= r(1:n))) &
    call fail('same state, different layer')
  ! Congruent spheres at phi0 = 0.5, beyond RSA's 0.38 in 3D: saturation, not a hang.
  state = start
  call rsa_layer(x_old(:, 1:0), r_old(1:0), box, [0.0_dp, 0.0_dp], 0.0_dp, 0.0_dp, 0.1_dp, 0.5_dp * 0.5_dp * 0.4_dp * 0.1_dp, &
                 law_congruent, 0.01_dp, 0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, .false., state, 2000, &
                 x, r, n, tries, status)
  if (status /= status_rsa_saturated) call fail('no saturation status at phi0 = 0.5')

  call check_periodic_layers()
  call check_cylinder_layer()
  call check_place()

  if (failures > 0) then
    print '(a, i0, a)', 'test_rsa: ', failures, ' failures'
    error stop 1
  end if
  print '(a, i0, a)', 'test_rsa: a layer of ', n2, ' spheres without overlap, inside slab and ' // &
    'walls; periodic, cylinder and rsa_place layers valid and reproducible'

contains

  !> Squared distance of the nearest image of b - a over shifts -1..1 periods along each
  !> periodic axis (period > 0), independent of the library's minimum image; enough
  !> for centres in [0, L), which check_valid checks and the old particles satisfy.
  pure real(dp) function image_d2(a, b, per)
    real(dp), intent(in) :: a(:), b(:), per(:)
    integer :: i1, i2, m(2), nd
    real(dp) :: dx(size(a))
    nd = size(a)
    m = 0
    where (per(1:nd - 1) > 0.0_dp) m(1:nd - 1) = 1
    image_d2 = huge(1.0_dp)
    do i2 = -m(2), m(2)
      do i1 = -m(1), m(1)
        dx = b - a
        dx(1) = dx(1) + i1 * per(1)
        if (nd == 3) dx(2) = dx(2) + i2 * per(2)
        image_d2 = min(image_d2, sum(dx**2))
      end do
    end do
  end function image_d2

  !> A layer (x, r)(1:n) is valid: inside the slab, inside the container (periodic axes:
  !> centre in [0, L); walls: wholly inside the box; cylinder: centre within R - r of
  !> the axis, up to round-off), no overlap with another new or any old particle
  !> (minimum image over the periods).
  subroutine check_valid(what, x_old, r_old, box, per, radius, z_lo, z_hi, x, r, n)
    character(*), intent(in) :: what
    real(dp), intent(in) :: x_old(:, :), r_old(:), box(:), per(:), radius, z_lo, z_hi
    real(dp), intent(in) :: x(:, :), r(:)
    integer, intent(in) :: n
    integer :: i, j, k, nd, bad_box, bad_slab, bad_overlap
    real(dp), parameter :: tol = 1.0e-12_dp
    nd = size(x, 1)
    bad_box = 0
    bad_slab = 0
    bad_overlap = 0
    do i = 1, n
      if (x(nd, i) - r(i) < z_lo - tol .or. x(nd, i) + r(i) > z_hi + tol) bad_slab = bad_slab + 1
      if (radius > 0.0_dp) then
        if (sqrt(sum(x(1:nd - 1, i)**2)) > radius - r(i) + tol) bad_box = bad_box + 1
      else
        do k = 1, nd - 1
          if (per(k) > 0.0_dp) then
            if (x(k, i) < 0.0_dp .or. x(k, i) >= per(k)) bad_box = bad_box + 1
          else
            if (x(k, i) - r(i) < -tol .or. x(k, i) + r(i) > box(k) + tol) bad_box = bad_box + 1
          end if
        end do
      end if
      do j = 1, size(r_old)
        if (image_d2(x(:, i), x_old(:, j), per) < (r(i) + r_old(j))**2) bad_overlap = bad_overlap + 1
      end do
      do j = i + 1, n
        if (image_d2(x(:, i), x(:, j), per) < (r(i) + r(j))**2) bad_overlap = bad_overlap + 1
      end do
    end do
    if (bad_box > 0) call fail(what // ': centre outside the container')
    if (bad_slab > 0) call fail(what // ': outside the slab')
    if (bad_overlap > 0) call fail(what // ': overlap (minimum image)')
  end subroutine check_valid

  !> rsa_layer with a Gaussian law in a periodic or cylindrical container, checked, run
  !> again from the same state for the same layer.
  subroutine check_layer(what, x_old, r_old, box, per, radius, z_lo, z_hi, phi, keep, &
                         min_count)
    character(*), intent(in) :: what
    real(dp), intent(in) :: x_old(:, :), r_old(:), box(:), per(:), radius, z_lo, z_hi, phi
    logical, intent(in) :: keep
    integer, intent(in) :: min_count
    integer, parameter :: cap = 3000
    real(dp) :: xa(size(x_old, 1), cap), ra(cap), xb(size(x_old, 1), cap), rb(cap), target, &
                area, vol
    integer(int64) :: s0(6), sa(6), sb(6), ta, tb
    integer :: na, nb, st, nd
    nd = size(x_old, 1)
    if (radius > 0.0_dp) then
      area = pi * radius**2
    else
      area = product(box(1:nd - 1))
    end if
    target = phi * area * (z_hi - z_lo)
    s0 = [987654321_int64, 123456789_int64, 55555_int64, 4242_int64, 77777_int64, 31337_int64]
    sa = s0
    call rsa_layer(x_old, r_old, box, per, radius, z_lo, z_hi, target, law_gaussian, 0.0_dp, &
                   0.012_dp, 0.003_dp, 0.006_dp, 0.02_dp, keep, sa, 100000, xa, ra, na, ta, st)
    if (st /= status_ok) then
      call fail(what // ': status not ok')
      print '(a, i0, a, i0, a, i0)', '  status ', st, ' n ', na, ' tries ', ta
      return
    end if
    if (na < min_count) call fail(what // ': too few particles')
    if (nd == 3) then
      vol = sum(4.0_dp / 3.0_dp * pi * ra(1:na)**3)
    else
      vol = sum(pi * ra(1:na)**2)
    end if
    if (vol < target) call fail(what // ': target volume not reached')
    if (vol - target > merge(4.0_dp / 3.0_dp * pi * 0.02_dp**3, pi * 0.02_dp**2, nd == 3)) &
      call fail(what // ': filled past the target by more than one particle')
    if (any(ra(1:na) < 0.006_dp) .or. any(ra(1:na) > 0.02_dp)) call fail(what // ': radius out of range')
    if (ta < na) call fail(what // ': fewer tries than particles')
    call check_valid(what, x_old, r_old, box, per, radius, z_lo, z_hi, xa, ra, na)
    sb = s0
    call rsa_layer(x_old, r_old, box, per, radius, z_lo, z_hi, target, law_gaussian, 0.0_dp, &
                   0.012_dp, 0.003_dp, 0.006_dp, 0.02_dp, keep, sb, 100000, xb, rb, nb, tb, st)
    if (nb /= na .or. tb /= ta .or. any(sb /= sa)) then
      call fail(what // ': same state, different count, tries or final state')
    else if (any(xb(:, 1:na) /= xa(:, 1:na)) .or. any(rb(1:na) /= ra(1:na))) then
      call fail(what // ': same state, different layer')
    end if
    if (all(sa == s0)) call fail(what // ': state not advanced')
  end subroutine check_layer

  subroutine check_periodic_layers()
    real(dp) :: xo(3, 4), ro(4), xo2(2, 2), ro2(2)
    ! Old spheres poking into the slab [0.1, 0.25] from below, straddling the seams
    ! (x near 0, the corner near (L, B), y near 0).
    xo(:, 1) = [0.004_dp, 0.12_dp, 0.09_dp]
    xo(:, 2) = [0.297_dp, 0.248_dp, 0.10_dp]
    xo(:, 3) = [0.15_dp, 0.001_dp, 0.095_dp]
    xo(:, 4) = [0.2_dp, 0.1_dp, 0.03_dp]          ! below the slab: ignored, still no overlap
    ro = [0.03_dp, 0.03_dp, 0.025_dp, 0.02_dp]
    call check_layer('periodic x, y', xo, ro, [0.3_dp, 0.25_dp], [0.3_dp, 0.25_dp], 0.0_dp, &
                     0.1_dp, 0.2_dp, 0.25_dp, .false., 100)
    call check_layer('periodic x, y, keep radius', xo, ro, [0.3_dp, 0.25_dp], &
                     [0.3_dp, 0.25_dp], 0.0_dp, 0.1_dp, 0.2_dp, 0.2_dp, .true., 100)
    ! x periodic, y walls.
    call check_layer('periodic x, walls y', xo(:, 1:2), ro(1:2), [0.3_dp, 0.25_dp], &
                     [0.3_dp, 0.0_dp], 0.0_dp, 0.1_dp, 0.2_dp, 0.25_dp, .false., 100)
    ! Narrow periods: cells of 2 r_max = 0.04 m give 2 cells along x (L = 0.09) and one
    ! along y (L = 0.05); a tall slab.
    call check_layer('narrow periods (2 and 1 cells)', xo(:, 1:1), [0.015_dp], &
                     [0.09_dp, 0.05_dp], [0.09_dp, 0.05_dp], 0.0_dp, 0.1_dp, 0.6_dp, 0.3_dp, &
                     .false., 20)
    call check_layer('narrow periods (3 cells)', xo(:, 1:0), ro(1:0), [0.13_dp, 0.045_dp], &
                     [0.13_dp, 0.045_dp], 0.0_dp, 0.0_dp, 0.5_dp, 0.3_dp, .false., 20)
    ! 2D, x periodic, discs; old discs straddling the seam.
    xo2(:, 1) = [0.003_dp, 0.05_dp]
    xo2(:, 2) = [0.399_dp, 0.052_dp]
    ro2 = [0.015_dp, 0.012_dp]
    call check_layer('2D periodic x', xo2, ro2, [0.4_dp], [0.4_dp], 0.0_dp, 0.05_dp, 0.25_dp, &
                     0.45_dp, .false., 60)
    call check_layer('2D narrow period (2 cells)', xo2(:, 1:1), ro2(1:1), [0.09_dp], [0.09_dp], &
                     0.0_dp, 0.05_dp, 0.6_dp, 0.45_dp, .false., 20)
  end subroutine check_periodic_layers

  subroutine check_cylinder_layer()
    real(dp) :: xo(3, 3), ro(3)
    ! Old spheres inside the cylinder R = 0.1, poking into the slab [0.05, 0.2].
    xo(:, 1) = [0.0_dp, 0.0_dp, 0.04_dp]
    xo(:, 2) = [0.07_dp, 0.0_dp, 0.045_dp]
    xo(:, 3) = [-0.05_dp, -0.05_dp, 0.03_dp]
    ro = [0.025_dp, 0.03_dp, 0.028_dp]
    call check_layer('cylinder', xo, ro, [0.2_dp, 0.2_dp], [0.0_dp, 0.0_dp], 0.1_dp, &
                     0.05_dp, 0.2_dp, 0.25_dp, .false., 100)
    call check_layer('cylinder, keep radius', xo, ro, [0.2_dp, 0.2_dp], [0.0_dp, 0.0_dp], &
                     0.1_dp, 0.05_dp, 0.2_dp, 0.2_dp, .true., 80)
    ! A thin cylinder, R = 0.03: few cells across.
    call check_layer('thin cylinder', xo(:, 1:1), [0.01_dp], [0.06_dp, 0.06_dp], &
                     [0.0_dp, 0.0_dp], 0.03_dp, 0.05_dp, 0.4_dp, 0.25_dp, .false., 20)
  end subroutine check_cylinder_layer

  !> rsa_place: radii largest first; a moderate request places all, one far past
  !> saturation leaves some out with status ok; placed ones valid, n_new = count(placed),
  !> unplaced slots zero; the same state gives the same placement.
  subroutine check_place()
    real(dp) :: xo(3, 2), ro(2)
    xo(:, 1) = [0.005_dp, 0.1_dp, 0.045_dp]
    xo(:, 2) = [0.0_dp, 0.0_dp, 0.04_dp]
    ro = [0.02_dp, 0.02_dp]
    call place_case('place box', xo(:, 1:1), ro(1:1), [0.3_dp, 0.25_dp], [0.0_dp, 0.0_dp], &
                    0.0_dp, 60, .true.)
    call place_case('place periodic', xo(:, 1:1), ro(1:1), [0.3_dp, 0.25_dp], &
                    [0.3_dp, 0.25_dp], 0.0_dp, 60, .true.)
    call place_case('place cylinder', xo(:, 2:2), ro(2:2), [0.2_dp, 0.2_dp], [0.0_dp, 0.0_dp], &
                    0.1_dp, 40, .true.)
    ! Requests of about four times the container's volume.
    call place_case('place periodic, saturated', xo(:, 1:1), ro(1:1), [0.1_dp, 0.1_dp], &
                    [0.1_dp, 0.1_dp], 0.0_dp, 300, .false.)
    call place_case('place cylinder, saturated', xo(:, 2:2), ro(2:2), [0.12_dp, 0.12_dp], &
                    [0.0_dp, 0.0_dp], 0.06_dp, 300, .false.)
    call place_case('place box, saturated', xo(:, 2:1), ro(2:1), [0.1_dp, 0.1_dp], &
                    [0.0_dp, 0.0_dp], 0.0_dp, 300, .false.)
  end subroutine check_place

  subroutine place_case(what, x_old, r_old, box, per, radius, m, all_fit)
    character(*), intent(in) :: what
    real(dp), intent(in) :: x_old(:, :), r_old(:), box(:), per(:), radius
    integer, intent(in) :: m
    logical, intent(in) :: all_fit
    real(dp), parameter :: z_lo = 0.05_dp, z_hi = 0.15_dp
    integer, parameter :: max_tries = 150
    real(dp) :: radii(m), xa(3, m), xb(3, m), xp(3, m), rp(m)
    logical :: pa(m), pb(m)
    integer(int64) :: s0(6), sa(6), sb(6), ta, tb
    integer :: k, na, nb, st, np
    ! Radii from 0.02 down to 0.006 m, largest first.
    do k = 1, m
      radii(k) = 0.02_dp - 0.014_dp * real(k - 1, dp) / real(max(1, m - 1), dp)
    end do
    s0 = [1111_int64, 2222_int64, 3333_int64, 4444_int64, 5555_int64, 6666_int64]
    sa = s0
    call rsa_place(x_old, r_old, box, per, radius, z_lo, z_hi, radii, sa, max_tries, xa, pa, &
                   na, ta, st)
    if (st /= status_ok) then
      call fail(what // ': status not ok')
      return
    end if
    if (na /= count(pa)) call fail(what // ': n_new /= count(placed)')
    if (all_fit .and. na /= m) call fail(what // ': a moderate request left radii out')
    if (.not. all_fit .and. (na == m .or. na == 0)) &
      call fail(what // ': far past saturation, yet all or none placed')
    if (ta < m .or. ta > int(m, int64) * max_tries) call fail(what // ': tries out of range')
    if (any(xa(:, 1:m) /= 0.0_dp .and. spread(.not. pa, 1, 3))) &
      call fail(what // ': an unplaced radius has a position')
    np = 0
    do k = 1, m
      if (.not. pa(k)) cycle
      np = np + 1
      xp(:, np) = xa(:, k)
      rp(np) = radii(k)
    end do
    call check_valid(what, x_old, r_old, box, per, radius, z_lo, z_hi, xp, rp, np)
    sb = s0
    call rsa_place(x_old, r_old, box, per, radius, z_lo, z_hi, radii, sb, max_tries, xb, pb, &
                   nb, tb, st)
    if (nb /= na .or. tb /= ta .or. any(sb /= sa) .or. any(pb .neqv. pa) .or. any(xb /= xa)) &
      call fail(what // ': same state, different placement')
  end subroutine place_case

  subroutine fail(what)
    character(*), intent(in) :: what
    failures = failures + 1
    print '(a)', 'test_rsa: ' // what
  end subroutine fail
end program test_rsa
