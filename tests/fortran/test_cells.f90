!> Linked cells and the half neighbour list against brute-force pairs, on random
!> polydisperse sets (size ratio up to 10) in 2D and 3D, with particles touching walls;
!> then periodic sets (x periodic in 2D, x and y periodic in 3D, y only in 3D), with
!> particles straddling the seam and periods of 1, 2, 3 and more cells, against a brute
!> force over the images -2..2 of every pair (not the library's min_image).
program test_cells
  use pypack_kinds, only: dp, status_ok, status_invalid_input
  use pypack_cells, only: cell_grid, neighbour_list, grid_build, neighbour_list_build
  implicit none (type, external)
  integer :: failures, trial
  integer, allocatable :: seed(:)
  integer :: nseed
  logical :: seen_cells(3)         ! periodic axes with 1, 2, 3 cells were exercised

  call random_seed(size=nseed)
  allocate(seed(nseed))
  seed = 20160123
  call random_seed(put=seed)
  failures = 0
  do trial = 1, 6
    call check_set(2, 400, 10.0_dp, 0.0_dp, failures)
    call check_set(3, 400, 10.0_dp, 0.0_dp, failures)
    call check_set(2, 300, 1.0_dp, 0.0_dp, failures)
    call check_set(3, 300, 3.0_dp, 0.05_dp, failures)    ! near-field cut-off above 2 r_max
  end do

  seen_cells = .false.
  do trial = 1, 4
    ! Generous periods: many cells per periodic axis.
    call check_periodic(2, 300, [1.0_dp, 0.0_dp, 0.0_dp], 1.0_dp, 10.0_dp, 0.0_dp, failures)
    call check_periodic(3, 300, [1.0_dp, 0.8_dp, 0.0_dp], 1.0_dp, 5.0_dp, 0.0_dp, failures)
    call check_periodic(3, 200, [0.0_dp, 0.7_dp, 0.0_dp], 1.0_dp, 3.0_dp, 0.05_dp, failures)
    ! Small periods, in units of the cell size: 2 cells (2.0 and 2.7) and 3 cells (3.2).
    call check_periodic(2, 40, [2.0_dp, 0.0_dp, 0.0_dp], -1.0_dp, 2.0_dp, 0.0_dp, failures)
    call check_periodic(2, 60, [3.2_dp, 0.0_dp, 0.0_dp], -1.0_dp, 2.0_dp, 0.0_dp, failures)
    call check_periodic(3, 60, [2.0_dp, 2.0_dp, 0.0_dp], -1.0_dp, 2.0_dp, 0.0_dp, failures)
    call check_periodic(3, 80, [2.7_dp, 3.2_dp, 0.0_dp], -1.0_dp, 2.0_dp, 0.0_dp, failures)
    call check_periodic(3, 80, [3.2_dp, 3.2_dp, 0.0_dp], -1.0_dp, 3.0_dp, 0.03_dp, failures)
    ! Few particles and one stray far up the open axis: the grid enlarges its cells and
    ! a short periodic axis ends with a single cell.
    call check_periodic(2, 12, [2.2_dp, 0.0_dp, 0.0_dp], -200.0_dp, 1.0_dp, 0.0_dp, failures)
    call check_periodic(3, 12, [2.2_dp, 2.5_dp, 0.0_dp], -200.0_dp, 1.0_dp, 0.0_dp, failures)
  end do
  if (.not. all(seen_cells)) then
    failures = failures + 1
    print '(a, 3l2)', 'periodic axes with 1, 2, 3 cells not all exercised: ', seen_cells
  end if
  call check_short_period()

  if (failures > 0) then
    print '(a, i0, a)', 'test_cells: ', failures, ' failures'
    error stop 1
  end if
  print '(a)', 'test_cells: all neighbour lists equal brute force, open and periodic'

contains

  subroutine check_set(nd, n, ratio, cutoff, failures)
    integer, intent(in) :: nd, n
    real(dp), intent(in) :: ratio, cutoff
    integer, intent(inout) :: failures
    real(dp) :: x(nd, n), r(n), u(nd), box, skin, reach, rmin
    logical :: listed(n, n)
    type(cell_grid) :: grid
    type(neighbour_list) :: nl
    integer :: i, j, k, status, nbrute

    box = 1.0_dp
    rmin = 0.004_dp
    do i = 1, n
      call random_number(u)
      r(i) = rmin * ratio**u(1)                            ! log-uniform in [rmin, ratio*rmin]
      call random_number(u)
      x(:, i) = r(i) + u * (box - 2.0_dp * r(i))
      if (mod(i, 7) == 0) x(1, i) = r(i)                   ! touching the wall x = 0
      if (mod(i, 11) == 0) x(nd, i) = r(i)                 ! resting on the floor
      if (mod(i, 13) == 0) x(1, i) = box - r(i)            ! touching the wall x = L
    end do
    skin = 0.2_dp * rmin
    call grid_build(grid, x, max(2.0_dp * maxval(r), cutoff) + skin, status)
    if (status /= status_ok) then
      failures = failures + 1
      return
    end if
    call neighbour_list_build(nl, grid, x, r, cutoff, skin)

    listed = .false.
    do i = 1, n
      do k = nl%start(i), nl%start(i + 1) - 1
        j = nl%items(k)
        if (j <= i .or. listed(i, j)) then                 ! half list, each pair once
          failures = failures + 1
          print '(a, 2i6)', 'bad or duplicate pair ', i, j
        end if
        listed(i, j) = .true.
      end do
    end do
    nbrute = 0
    do i = 1, n
      do j = i + 1, n
        reach = max(r(i) + r(j), cutoff) + skin
        if (sum((x(:, j) - x(:, i))**2) < reach**2) then
          nbrute = nbrute + 1
          if (.not. listed(i, j)) then
            failures = failures + 1
            print '(a, 2i6)', 'missing pair ', i, j
          end if
        else if (listed(i, j)) then
          failures = failures + 1
          print '(a, 2i6)', 'spurious pair ', i, j
        end if
      end do
    end do
    if (nbrute /= nl%npairs) failures = failures + 1
  end subroutine check_set

  !> A periodic set: axis k is periodic when per(k) > 0. If span > 0, per is in metres
  !> and the open axes span [0, span]; if span < 0, per is in units of the minimum
  !> cell size and the open axes span |span| cell sizes. Some particles sit on the seam
  !> (x = 0, x just above 0, x just below L, straddling it by up to r), a few lie
  !> slightly outside [0, L) or exactly at L, which the grid must wrap.
  subroutine check_periodic(nd, n, per, span, ratio, cutoff, failures)
    integer, intent(in) :: nd, n
    real(dp), intent(in) :: per(3), span, ratio, cutoff
    integer, intent(inout) :: failures
    real(dp) :: x(nd, n), r(n), u(nd), period(3), ext(nd), skin, reach, rmin, rmax, &
                min_size, d2, d2min, dx(nd), s(nd)
    logical :: listed(n, n), periodic(nd)
    type(cell_grid) :: grid
    type(neighbour_list) :: nl
    integer :: i, j, k, status, nbrute, img(3), a1, a2

    rmin = 0.004_dp
    rmax = rmin * ratio
    skin = 0.2_dp * rmin
    min_size = max(2.0_dp * rmax, cutoff) + skin
    period = 0.0_dp
    if (span > 0.0_dp) then
      period(1:nd) = per(1:nd)
      ext = span
    else
      period(1:nd) = per(1:nd) * min_size
      ext = abs(span) * min_size
    end if
    periodic = period(1:nd) > 0.0_dp
    where (periodic) ext = period(1:nd)
    do i = 1, n
      call random_number(u)
      r(i) = rmin * ratio**u(1)
      call random_number(u)
      x(:, i) = u * ext
      if (nd == 3) x(nd, i) = r(i) + u(nd) * (ext(nd) - 2.0_dp * r(i))
      do k = 1, nd - 1
        if (.not. periodic(k)) cycle
        call random_number(u)
        select case (mod(i + 3 * k, 9))
        case (0)
          x(k, i) = u(1) * r(i)                            ! straddling the seam from above
        case (1)
          x(k, i) = period(k) - u(1) * r(i)                ! ... from below
        case (2)
          x(k, i) = 0.0_dp                                 ! centre on the seam
        case (3)
          if (mod(i, 4) == 0) x(k, i) = -0.5_dp * u(1) * r(i)            ! just below 0
          if (mod(i, 4) == 1) x(k, i) = period(k)                        ! exactly L
          if (mod(i, 4) == 2) x(k, i) = period(k) + 0.5_dp * u(1) * r(i) ! just above L
        end select
      end do
    end do
    ! A stray particle far up the open axis, the others within 3 cell sizes of the floor.
    if (span <= -100.0_dp) x(nd, 2:n) = x(nd, 2:n) * (3.0_dp / abs(span))
    call grid_build(grid, x, min_size, status, period)
    if (status /= status_ok) then
      failures = failures + 1
      print '(a, 3f8.3)', 'periodic grid_build failed for period / min_size ', period / min_size
      return
    end if
    do k = 1, nd
      if (periodic(k) .and. grid%ncell(k) <= 3) seen_cells(grid%ncell(k)) = .true.
    end do
    call neighbour_list_build(nl, grid, x, r, cutoff, skin)

    listed = .false.
    do i = 1, n
      do k = nl%start(i), nl%start(i + 1) - 1
        j = nl%items(k)
        if (j <= i .or. j > n) then
          failures = failures + 1
          print '(a, 2i6)', 'periodic: bad pair ', i, j
          cycle
        end if
        if (listed(i, j)) then
          failures = failures + 1
          print '(a, 2i6, a, 3i3)', 'periodic: duplicate pair ', i, j, ' ncell ', grid%ncell
        end if
        listed(i, j) = .true.
      end do
    end do
    ! Brute force: the smallest distance over the images -2..2 along each periodic axis.
    img = 0
    where (periodic) img(1:nd) = 2
    nbrute = 0
    do i = 1, n
      do j = i + 1, n
        d2min = huge(1.0_dp)
        do a2 = -img(2), img(2)
          do a1 = -img(1), img(1)
            s = 0.0_dp
            s(1) = a1 * period(1)
            s(2) = a2 * period(2)
            dx = x(:, j) - x(:, i) + s
            d2 = sum(dx**2)
            d2min = min(d2min, d2)
          end do
        end do
        reach = max(r(i) + r(j), cutoff) + skin
        if (d2min < reach**2) then
          nbrute = nbrute + 1
          if (.not. listed(i, j)) then
            failures = failures + 1
            print '(a, 2i6, a, 3i3)', 'periodic: missing pair ', i, j, ' ncell ', grid%ncell
          end if
        else if (listed(i, j)) then
          failures = failures + 1
          print '(a, 2i6, a, 3i3)', 'periodic: spurious pair ', i, j, ' ncell ', grid%ncell
        end if
      end do
    end do
    if (nbrute /= nl%npairs) then
      failures = failures + 1
      print '(a, 2i6)', 'periodic: pair count, brute force ', nl%npairs, nbrute
    end if
  end subroutine check_periodic

  !> A period shorter than two cells is refused; exactly two cells are accepted.
  subroutine check_short_period()
    type(cell_grid) :: grid
    real(dp) :: x(3, 4)
    integer :: status
    x = 0.05_dp
    x(1, :) = [0.01_dp, 0.02_dp, 0.03_dp, 0.04_dp]
    call grid_build(grid, x(1:2, :), 0.1_dp, status, [0.199_dp, 0.0_dp, 0.0_dp])
    if (status /= status_invalid_input) call short_fail('2D x period 1.99 min_size accepted')
    call grid_build(grid, x, 0.1_dp, status, [0.5_dp, 0.19_dp, 0.0_dp])
    if (status /= status_invalid_input) call short_fail('3D y period 1.9 min_size accepted')
    call grid_build(grid, x, 0.1_dp, status, [0.2_dp, 0.2_dp, 0.0_dp])
    if (status /= status_ok) call short_fail('3D period = 2 min_size refused')
  end subroutine check_short_period

  subroutine short_fail(what)
    character(*), intent(in) :: what
    failures = failures + 1
    print '(a)', 'test_cells: ' // what
  end subroutine short_fail
end program test_cells
