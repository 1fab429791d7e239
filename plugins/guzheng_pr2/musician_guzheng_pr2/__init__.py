"""musician plugin guzheng_pr2."""
