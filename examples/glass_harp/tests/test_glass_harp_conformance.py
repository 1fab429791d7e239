from musician.conformance import parametrize_with_checks


@parametrize_with_checks("glass_harp")
def test_glass_harp(check):
    check()
