!> Linked cells and the half neighbour list against brute-force pairs, on random
!> polydisperse sets (size ratio up to 10) in 2D and 3D, with particles touching walls.
program test_cells
  use pypack_kinds, only: dp, status_ok
  use pypack_cells, only: cell_grid, neighbour_list, grid_build, neighbour_list_build
  implicit none (type, external)
  integer :: failures, trial
  integer, allocatable :: seed(:)
  integer :: nseed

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
  if (failures > 0) then
    print '(a, i0, a)', 'test_cells: ', failures, ' failures'
    error stop 1
  end if
  print '(a)', 'test_cells: all neighbour lists equal brute force'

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
end program test_cells
