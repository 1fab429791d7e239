from musician.conformance import parametrize_with_checks


@parametrize_with_checks("drum_pad")
def test_drum_pad(check):
    check()
